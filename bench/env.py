"""Time MorphingGullWing-v0's step with a fresh random action every step (wings always moving).

    python bench/env.py [--steps N] [--rounds R] [--json FILE] [--cold WORKERS]
                        [--memory STEPS] [--substep-episodes N]

Default settings, one process. The headline figures come from loops with nothing timed
inside them, run in R rounds taken in turn (5 by default, N / R steps each): one env
(``steps_per_s``), the same with ``step_diagnostics=True`` (``diagnostics_steps_per_s``),
the batched env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``, N = 64:
``batched_steps_per_s``), the same with ``step_diagnostics=True``
(``batched_diagnostics_steps_per_s``) and gymnasium's Pendulum-v1 as a yardstick. Each
figure is its median round, with the slowest and fastest round and all steps over all
the time beside it. The single env with exact lattice bases instead of the table
(``exact_steps_per_s``) is timed first. A second run of one env then reports the
share of the step spent in the physics call (with the default tabulated aero, the
env's one compiled call per step: commands, actuators, RK4, diagnostics, observation,
reward terms and termination checks; with ``aero="exact"``, ``Simulator.step``, whose
lattice work, basis builds and exact solves are reported wherever they happen) and in
the Python outside it (the env's and gymnasium's wrappers', and this loop's action
draws); the env's own Python is measured with the compiled call stubbed out
(``env_python_us_per_step``), and the compiled call is split inside numba (table
evaluations, right-hand sides, the cost of calling it). CPU time is reported beside
wall time throughout.

Beside jsbgym (the ``bench`` extra; skipped with a note when it is not installed), in the
same rounds and with the same random-action loop: MorphingGullWing-v1 at its defaults
(50 Hz) and at the RL recipe's settings (``control_hz=10``, ``action_mode="rate"``,
agents/hyperparams/ppo.yml), and jsbgym's C172 heading task (5 Hz). For each, beside the
headline one env (v0, 50 Hz), ``peers`` holds steps/s, the control period, simulated
seconds per second (steps/s x control period), the resets in its loop, the same with the
resets' time taken out (the loops beside jsbgym), steps/s over Pendulum-v1's, and our
simulated seconds per second over jsbgym's. The RL recipe's env is also timed there at
2 and 1 RK4 substeps per 100 ms step instead of v1's 5, and ``substep_errors`` gives what
those cost in accuracy: the largest roll, pitch, heading, airspeed and altitude
differences from a 2.5 ms reference over test episodes flown by the shipped PPO policy
(closed loop) and over the reference's actions replayed (open loop). The run's date and
the load average at its start and end are recorded too.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import morphgym  # noqa: F401  (registers the env)
from morphgym.envs.tasks import wrap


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


def _warm_env(seed: int, env_id: str = "MorphingGullWing-v0", **kw):
    """gym.make's env after 20 random-action steps (kernels loaded, trim cached), reset
    with seed; returns (env, rng)."""
    env = gym.make(env_id, **kw)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        _, _, te, tr, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if te or tr:
            env.reset()
    env.reset(seed=seed)
    return env, rng


def _random_steps(env, rng, steps: int) -> tuple[float, float, int]:
    """steps random-action steps, resetting where an episode ends: (wall s, CPU s,
    resets)."""
    resets = 0
    t0 = time.perf_counter()
    c0 = time.process_time()
    for _ in range(steps):
        a = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            resets += 1
            env.reset()
    return time.perf_counter() - t0, time.process_time() - c0, resets


def _summary(rounds: list[tuple[int, float, float]]) -> dict:
    """(steps, wall s, CPU s) per round: the median round's steps/s (the headline), the
    slowest and fastest round, and all steps over all the time."""
    rates = sorted(n / w for n, w, _ in rounds)
    n = sum(r[0] for r in rounds)
    return {
        "steps_per_s": float(np.median(rates)),
        "min_steps_per_s": rates[0],
        "max_steps_per_s": rates[-1],
        "overall_steps_per_s": n / sum(r[1] for r in rounds),
        "steps_per_cpu_s": float(np.median([n_ / c for n_, _, c in rounds])),
        "rounds_steps_per_s": [n_ / w for n_, w, _ in rounds],
        "steps": n,
    }


# --- beside jsbgym: simulated seconds per second ------------------------------------

JSBGYM_ID = "C172-HeadingControlTask-Shaping.STANDARD-NoFG-v0"
# agents/hyperparams/ppo.yml's MorphingGullWing-v1 entry (the RL recipe's env_kwargs)
RL_RECIPE_KWARGS = {"actuation": "antisymmetric", "step_diagnostics": False,
                    "control_hz": 10.0, "episode_s": 35.0, "action_mode": "rate"}  # fmt: skip
# our loops beside jsbgym, besides the headline one env ("default", v0 at 50 Hz)
OUR_PEERS = {
    "ours_v1_default": ("MorphingGullWing-v1", {}),
    "ours_v1_rl_10hz": ("MorphingGullWing-v1", RL_RECIPE_KWARGS),
    # the same at fewer RK4 substeps per 100 ms step (v1's default is 5 of 20 ms): what
    # fewer substeps would buy, their error against a fine reference in substep_errors
    "ours_v1_rl_10hz_2sub": ("MorphingGullWing-v1", {**RL_RECIPE_KWARGS, "substeps": 2}),
    "ours_v1_rl_10hz_1sub": ("MorphingGullWing-v1", {**RL_RECIPE_KWARGS, "substeps": 1}),
}
# substep_errors: the RL recipe's env at these RK4 substeps per 100 ms step against
# REF_SUBSTEPS (2.5 ms), flown by the shipped PPO policy
ERROR_SUBSTEPS = (1, 2, 5)
REF_SUBSTEPS = 40
SHIPPED_PPO = Path(__file__).resolve().parent.parent / "agents/pretrained/ppo_antisymmetric_v1.zip"


def _peer_steps(env, rng, steps: int) -> tuple[float, float, int, float]:
    """:func:`_random_steps`'s loop (a fresh uniform action in [-1, 1] every step, a reset
    where an episode ends) in the action space's dtype, with the wall time of its resets
    summed apart: (wall s, CPU s, resets, wall s in resets)."""
    shape, dtype = env.action_space.shape, env.action_space.dtype
    resets, in_resets = 0, 0.0
    t0 = time.perf_counter()
    c0 = time.process_time()
    for _ in range(steps):
        a = rng.uniform(-1.0, 1.0, shape).astype(dtype)
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            resets += 1
            t1 = time.perf_counter()
            env.reset()
            in_resets += time.perf_counter() - t1
    return time.perf_counter() - t0, time.process_time() - c0, resets, in_resets


def jsbgym_peer(seed: int):
    """jsbgym's C172 heading task (``gym.make``, 20 random-action steps taken, reset with
    ``seed``) and its control period, the agent interaction period (JSBSim steps per agent
    step over JSBSim's rate: 12 / 60 Hz = 0.2 s), checked against JSBSim's own clock over
    one step: (env, rng, period s, versions); None, with a printed note, if jsbgym is not
    importable."""
    try:
        import jsbgym  # noqa: F401  (registers its envs)
    except ImportError as e:
        print(f"jsbgym peer skipped: jsbgym is not importable ({e}); it is in the bench "
              "extra: pip install -e '.[bench]'")  # fmt: skip
        return None
    from importlib.metadata import PackageNotFoundError, version

    env = gym.make(JSBGYM_ID)
    u = env.unwrapped
    period = u.sim_steps_per_agent_step / u.JSBSIM_DT_HZ
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    t0 = u.sim.get_sim_time()
    env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
    clock = u.sim.get_sim_time() - t0
    if abs(clock - period) > 1e-6 * period:
        raise RuntimeError(f"jsbgym: one agent step advanced JSBSim by {clock} s, not {period}")
    _peer_steps(env, rng, 19)
    env.reset(seed=seed)
    versions = {}
    for pkg in ("jsbgym", "jsbsim"):
        try:
            versions[pkg] = version(pkg)
        except PackageNotFoundError:
            versions[pkg] = None
    return env, rng, period, versions


def peer_summary(out: dict, info: dict, skipped: str | None) -> dict:
    """The ``peers`` entry: for each loop beside jsbgym its figures (:func:`_summary`),
    control period, resets and simulated seconds per second (steps/s x control period;
    median, slowest and fastest round); with resets excluded where the loop timed them;
    its steps/s over Pendulum-v1's in the same rounds; and the ratio of our simulated
    seconds per second to jsbgym's (ratio of the medians, and the range of the ratios
    round by round). ``out``: key -> [(steps, wall, CPU)], with "pendulum" among them;
    ``info``: key -> dict of the loop's env id, kwargs, period, resets and reset times."""
    pend = _summary(out["pendulum"])["steps_per_s"]
    res = {}
    for key, meta in info.items():
        r = _summary(out[key])
        p = meta["control_period_s"]
        r.update(
            env_id=meta["env_id"], kwargs=meta.get("kwargs", {}), control_period_s=p,
            control_hz=1.0 / p, episodes_reset=meta["episodes_reset"],
            sim_s_per_s=p * r["steps_per_s"], min_sim_s_per_s=p * r["min_steps_per_s"],
            max_sim_s_per_s=p * r["max_steps_per_s"],
            steps_per_pendulum_step=r["steps_per_s"] / pend,
        )  # fmt: skip
        if "reset_wall" in meta:
            walls = [w - rw for (_, w, _), rw in zip(out[key], meta["reset_wall"], strict=True)]
            rates = [n / w for (n, _, _), w in zip(out[key], walls, strict=True)]
            r["steps_per_s_resets_excluded"] = float(np.median(rates))
            r["sim_s_per_s_resets_excluded"] = p * r["steps_per_s_resets_excluded"]
            if meta["episodes_reset"]:
                r["reset_ms"] = 1e3 * sum(meta["reset_wall"]) / meta["episodes_reset"]
        if "versions" in meta:
            r["versions"] = meta["versions"]
        res[key] = r
    if skipped is not None:
        res["jsbgym"] = {"skipped": skipped, "env_id": JSBGYM_ID}
        return res
    jr = res["jsbgym"]
    for key, r in res.items():
        if key == "jsbgym":
            continue
        per_round = [
            (n * r["control_period_s"] / w) / (m * jr["control_period_s"] / v)
            for (n, w, _), (m, v, _) in zip(out[key], out["jsbgym"], strict=True)
        ]
        r["sim_s_per_s_ratio_to_jsbgym"] = r["sim_s_per_s"] / jr["sim_s_per_s"]
        r["min_round_ratio_to_jsbgym"] = min(per_round)
        r["max_round_ratio_to_jsbgym"] = max(per_round)
        if "sim_s_per_s_resets_excluded" in r:
            r["sim_s_per_s_ratio_to_jsbgym_resets_excluded"] = (
                r["sim_s_per_s_resets_excluded"] / jr["sim_s_per_s_resets_excluded"]
            )
    return res


PEER_LABELS = {
    "ours_v0_default": "v0, default",
    "ours_v1_default": "v1, default",
    "ours_v1_rl_10hz": "v1, RL recipe",
    "ours_v1_rl_10hz_2sub": "  2 substeps",
    "ours_v1_rl_10hz_1sub": "  1 substep",
    "jsbgym": "jsbgym C172",
}


def print_peers(peers: dict) -> None:
    """The loops beside jsbgym, one line each, and the ratios to jsbgym."""
    print("beside jsbgym (same rounds): steps/s median round, control period, simulated "
          "seconds per second; resets in the loop")  # fmt: skip
    for key, label in PEER_LABELS.items():
        r = peers.get(key)
        if r is None:
            continue
        if "skipped" in r:
            print(f"{label:15s} skipped: {r['skipped']}")
            continue
        line = (f"{label:15s} {r['steps_per_s']:7.0f} steps/s x {r['control_period_s']:.3f} s "
                f"= {r['sim_s_per_s']:6.0f} sim s/s [{r['min_sim_s_per_s']:.0f}, "
                f"{r['max_sim_s_per_s']:.0f}]; {r['episodes_reset']} resets in {r['steps']} "
                f"steps; {r['steps_per_pendulum_step']:.2f} Pendulum-v1 steps/s")  # fmt: skip
        if "sim_s_per_s_resets_excluded" in r:
            line += f"; resets excluded {r['sim_s_per_s_resets_excluded']:.0f} sim s/s"
        if "sim_s_per_s_ratio_to_jsbgym" in r:
            line += (f"; {r['sim_s_per_s_ratio_to_jsbgym']:.2f}x jsbgym's (rounds "
                     f"{r['min_round_ratio_to_jsbgym']:.2f}-"
                     f"{r['max_round_ratio_to_jsbgym']:.2f}x)")  # fmt: skip
        print(line)


def _fly(env, seed, policy=None, actions=None):
    """One episode of env reset with seed, flown by policy (closed loop) or by the
    given actions (open loop, until they run out or the episode ends): (actions taken,
    (steps, 5) roll, pitch, heading (deg), airspeed (m/s), altitude (m))."""
    obs, info = env.reset(seed=seed)
    if policy is not None:
        policy.reset(obs, info)
    taken, rows = [], []
    done, k = False, 0
    while not done and (actions is None or k < len(actions)):
        a = policy(obs, info) if policy is not None else actions[k]
        obs, _, te, tr, info = env.step(a)
        taken.append(np.asarray(a, np.float64))
        y = env.unwrapped._y
        rows.append((math.degrees(info["roll"]), math.degrees(info["pitch"]),
                     math.degrees(info["heading"]), info["airspeed"], -float(y[2])))  # fmt: skip
        done, k = te or tr, k + 1
    return taken, np.array(rows)


def _differences(a, b) -> dict:
    """Largest differences over the common length of two :func:`_fly` records (the
    heading wrapped to +-180 deg)."""
    n = min(len(a), len(b))
    d = np.abs(a[:n] - b[:n])
    d[:, 2] = np.degrees(np.abs(wrap(np.radians(a[:n, 2] - b[:n, 2]))))
    keys = ("roll_deg", "pitch_deg", "heading_deg", "airspeed_m_s", "altitude_m")
    return {k: float(d[:, i].max()) for i, k in enumerate(keys)} | {"steps": int(n)}


def substep_errors(episodes: int) -> dict | None:
    """The RL recipe's env (10 Hz, rate actions) at ERROR_SUBSTEPS RK4 substeps per step
    against REF_SUBSTEPS (2.5 ms) on ``episodes`` test episodes (the evaluation
    protocol's seeds 100000.., whatever ``--seed``):
    ``closed_loop``, the shipped PPO policy (agents/pretrained/ppo_antisymmetric_v1,
    trained at 5) flying each; ``open_loop``, the reference flight's actions replayed, so
    that the differences are the integration's alone. For each substep count, the
    largest differences over each episode (roll, pitch, heading in deg, airspeed in m/s,
    altitude in m): their median and maximum over the episodes, with the episodes' end
    reasons. None, with a note, without stable-baselines3 or the shipped policy."""
    import sys

    root = str(SHIPPED_PPO.parents[2])  # the repository: agents/ beside morphgym/
    if root not in sys.path:
        sys.path.insert(0, root)
    try:
        from agents.policies import SB3Policy
    except ImportError as e:
        print(f"substep errors skipped: {e} (the dev or train extra)")
        return None
    if not SHIPPED_PPO.exists():
        print(f"substep errors skipped: {SHIPPED_PPO} is missing")
        return None

    def make(sub):
        return gym.make("MorphingGullWing-v1", **{**RL_RECIPE_KWARGS, "substeps": sub})

    ref_env = make(REF_SUBSTEPS)
    dt = ref_env.unwrapped.dt
    policy = SB3Policy(str(SHIPPED_PPO), env=ref_env)
    seeds = [100_000 + i for i in range(episodes)]
    ref = [_fly(ref_env, s, policy) for s in seeds]
    ref_env.close()
    out = {"reference_substeps": REF_SUBSTEPS, "reference_rk4_step_s": dt / REF_SUBSTEPS,
           "control_period_s": dt, "seeds": seeds, "policy": SHIPPED_PPO.name,
           "reference_steps": [len(r[1]) for r in ref]}  # fmt: skip
    for sub in ERROR_SUBSTEPS:
        env = make(sub)
        pol = SB3Policy(str(SHIPPED_PPO), env=env)
        row = {}
        for mode in ("closed_loop", "open_loop"):
            per = []
            for s, (acts, rec) in zip(seeds, ref, strict=True):
                _, got = _fly(env, s, pol) if mode == "closed_loop" else _fly(env, s, None, acts)
                per.append(_differences(rec, got) | {"steps_flown": len(got)})
            keys = [k for k in per[0] if k not in ("steps", "steps_flown")]
            row[mode] = {
                "median": {k: float(np.median([p[k] for p in per])) for k in keys},
                "max": {k: float(max(p[k] for p in per)) for k in keys},
                "episodes": per,
            }
        env.close()
        out[f"substeps_{sub}"] = {"rk4_step_s": dt / sub, **row}
    return out


def print_substep_errors(se: dict) -> None:
    print(f"RK4 substeps per {1e3 * se['control_period_s']:g} ms step against "
          f"{se['reference_substeps']} ({1e3 * se['reference_rk4_step_s']:g} ms), "
          f"{len(se['seeds'])} test episodes of {se['policy']}: largest difference over an "
          "episode, median [max] over the episodes")  # fmt: skip
    for sub in ERROR_SUBSTEPS:
        r = se[f"substeps_{sub}"]
        for mode in ("closed_loop", "open_loop"):
            m, x = r[mode]["median"], r[mode]["max"]
            print(
                f"  {sub} substep(s) of {1e3 * r['rk4_step_s']:.0f} ms, {mode:11s}: "
                + ", ".join(f"{k} {m[k]:.3g} [{x[k]:.3g}]" for k in m)
            )


def interleaved(steps: int, seed: int, rounds: int) -> dict:
    """The headline figures: one env and the batched env (N = 64), each at default
    settings and with ``step_diagnostics=True``, and Pendulum-v1, each run in ``rounds``
    rounds taken in turn, with nothing timed inside a round's loop. Each figure is its
    median round: on a shared machine the speed drifts by up to 2x from one second to
    the next, and rounds in turn put every figure through the same drift. Envs persist
    across rounds (episodes continue and restart as they end).

    The same rounds time the loops beside jsbgym (``peers``, :func:`peer_summary`):
    MorphingGullWing-v1 at its defaults (50 Hz) and at the RL recipe's settings (10 Hz,
    rate actions), then jsbgym's C172 heading task (5 Hz), skipped with a note if jsbgym
    is not installed; the headline one env (v0, 50 Hz) is among them."""
    per = max(1, steps // rounds)
    env, rng = _warm_env(seed)
    env_d, rng_d = _warm_env(seed, step_diagnostics=True)
    venvs, vrngs = [], []
    for diag in (False, True):
        venv = gym.make_vec("MorphingGullWing-v0", num_envs=64, step_diagnostics=diag,
                            vectorization_mode="vector_entry_point")  # fmt: skip
        venv.reset(seed=seed)
        vrngs.append(np.random.default_rng(seed))
        venvs.append(venv)
    shape = (64,) + venvs[0].single_action_space.shape
    vsteps = max(1, per // 16)
    for venv, vrng in zip(venvs, vrngs, strict=True):
        for _ in range(3):
            venv.step(vrng.uniform(-1.0, 1.0, shape).astype(np.float32))
    pend = gym.make("Pendulum-v1")
    pend.reset(seed=seed)
    pend.action_space.seed(seed)
    # the loops beside jsbgym: ours at other settings, and jsbgym if it is installed
    peers, info = {}, {}
    for key, (env_id, kw) in OUR_PEERS.items():
        peers[key] = _warm_env(seed, env_id, **kw)
        info[key] = {"env_id": env_id, "kwargs": dict(kw),
                     "control_period_s": 1.0 / peers[key][0].unwrapped.control_hz}  # fmt: skip
    jsb = jsbgym_peer(seed)
    skipped = None
    if jsb is None:
        skipped = "jsbgym is not importable (the bench extra)"
    else:
        jenv, jrng, period, versions = jsb
        peers["jsbgym"] = (jenv, jrng)
        info["jsbgym"] = {"env_id": JSBGYM_ID, "control_period_s": period,
                          "versions": versions}  # fmt: skip
    for meta in info.values():
        meta.update(episodes_reset=0, reset_wall=[])
    out = {k: [] for k in ("default", "diagnostics", "batched_64", "batched_64_diagnostics",
                           "pendulum", *peers)}  # fmt: skip
    resets = {"default": 0, "diagnostics": 0}
    for _ in range(rounds):
        w, c, r = _random_steps(env, rng, per)
        out["default"].append((per, w, c))
        resets["default"] += r
        w, c, r = _random_steps(env_d, rng_d, per)
        out["diagnostics"].append((per, w, c))
        resets["diagnostics"] += r
        for key, venv, vrng in zip(("batched_64", "batched_64_diagnostics"), venvs, vrngs,
                                   strict=True):  # fmt: skip
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(vsteps):
                venv.step(vrng.uniform(-1.0, 1.0, shape).astype(np.float32))
            out[key].append((64 * vsteps, time.perf_counter() - t0, time.process_time() - c0))
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(4 * per):
            _, _, te, tr, _ = pend.step(pend.action_space.sample())
            if te or tr:
                pend.reset()
        out["pendulum"].append((4 * per, time.perf_counter() - t0, time.process_time() - c0))
        for key, (penv, prng) in peers.items():
            w, c, r, rw = _peer_steps(penv, prng, per)
            out[key].append((per, w, c))
            info[key]["episodes_reset"] += r
            info[key]["reset_wall"].append(rw)
    for e in (env, env_d, *venvs, pend, *(p[0] for p in peers.values())):
        e.close()
    # the headline one env (v0, default settings) beside jsbgym too
    v0 = {"env_id": "MorphingGullWing-v0", "kwargs": {},
          "control_period_s": 1.0 / env.unwrapped.control_hz,
          "episodes_reset": resets["default"]}  # fmt: skip
    info = {"ours_v0_default": v0, **info}
    peer_out = {k: out.pop(k) for k in peers}
    peer_out["ours_v0_default"] = out["default"]
    peer_out["pendulum"] = out["pendulum"]
    res = {k: _summary(v) for k, v in out.items()}
    res["peers"] = peer_summary(peer_out, info, skipped)
    for k, r in resets.items():
        res[k]["episodes_reset"] = r
    for k in ("batched_64", "batched_64_diagnostics"):
        res[k].update(num_envs=64, vector_steps=rounds * vsteps)
    res["rounds"] = rounds
    return res


def run_env(steps: int, seed: int, **kw) -> dict:
    """One env with its physics call, lattice work and diagnostics timed apart: the
    split of a step (the timers' own cost is in these figures)."""
    env, rng = _warm_env(seed, **kw)
    u = env.unwrapped
    sim = u.sim
    t_build = _Timer(sim.fast, "_build")
    t_exact = _Timer(sim.eom, "_aero")
    # the physics call: with the table aero one compiled call for the whole step
    # (actuators, RK4, diagnostics, observation, reward terms); else sim.step
    t_adv = _Timer(u, "_fused_call" if u._fuse else "_advance")
    # diagnostics outside it (not the compiled path), where the env has such a method
    t_diag = _Timer(u, "_diagnostics") if callable(getattr(u, "_diagnostics", None)) else None
    builds0 = sim.fast.n_basis_builds
    wall, cpu, resets = _random_steps(env, rng, steps)
    # resets are outside the per-step split: time them separately
    t_reset_total = 0.0
    for _ in range(5):
        t1 = time.perf_counter()
        env.reset()
        t_reset_total += time.perf_counter() - t1
    reset_s = t_reset_total / 5
    for t in (t_adv, t_build, t_diag, t_exact):
        if t is not None:
            t.undo()
    aero = t_build.total + t_exact.total
    step_wall = wall - resets * reset_s
    phys_s = t_adv.total
    diag_s = 0.0 if t_diag is None else t_diag.total
    python_s = step_wall - phys_s - diag_s
    out = {
        "steps": steps,
        "episodes_reset": resets,
        "steps_per_s": steps / wall,
        # CPU time of this process: on a shared machine less inflated by other load
        "steps_per_cpu_s": steps / cpu,
        "us_per_step": 1e6 * step_wall / steps,
        "reset_ms": 1e3 * reset_s,
        "compiled_step": u._stepper is not None,
        "fast_aero": "table" if getattr(sim.fast, "table", None) is not None else "exact",
        "share_physics_call": phys_s / step_wall,
        "share_lattice": aero / step_wall,
        "share_diagnostics_outside": diag_s / step_wall,
        "share_python_outside": python_s / step_wall,
        "physics_call_us": 1e6 * phys_s / steps,
        "python_outside_us": 1e6 * python_s / steps,
        "basis_builds_per_step": (sim.fast.n_basis_builds - builds0) / steps,
    }
    env.close()
    return out


def kernel_split(seed: int, reps: int = 3000) -> dict:
    """What one compiled control step is made of, timed inside compiled loops (no call
    overhead): a table evaluation of the load basis, a right-hand side of the EOM with
    the wings moving, and the whole step; plus the call overhead from Python (argument
    unboxing). At default settings the step does n_sub table evaluations (one per RK4
    substep) and 4 n_sub right-hand sides; with ``step_diagnostics=True`` one more of
    each, for the diagnostics at the state reached."""
    from numba import njit

    from morphgym.aero.table import table_basis_into
    from morphgym.dynamics.control_step import control_step_diag
    from morphgym.dynamics.fast import rhs_into

    @njit
    def loop_table(N, q, rho, tab, QF, QM, Jp, Mp, tws):
        for _ in range(N):
            q[0] += 1e-9  # a moving shape
            table_basis_into(q, rho, tab, QF, QM, Jp, Mp, tws)

    @njit
    def loop_rhs(N, y, qc, act, thrust, mass, aero, env, cache, ws, ydot):
        for _ in range(N):
            y[13] += 1e-12
            rhs_into(y, qc, 0.5, act, thrust, mass, aero, env, cache, ws, ydot)

    @njit
    def loop_step(Y0, Q, thr, h, n_sub, model, src, scr, out, diag_on):
        y = Y0.copy()
        for k in range(Q.shape[0]):
            if k % 50 == 0:
                y[:] = Y0
            control_step_diag(y, Q[k], thr, h, n_sub, model, src, scr, diag_on, out)

    env = gym.make("MorphingGullWing-v0")
    u = env.unwrapped
    env.reset(seed=seed)
    stp = u._stepper
    fp = stp.fp
    y0 = u._y.copy()
    n = u.n
    rng = np.random.default_rng(seed)
    Q = y0[13 : 13 + n] + rng.uniform(-0.1, 0.1, (reps, n))
    out = np.zeros((10, 3))
    args = (0.5, stp.h, u.substeps, fp.model, stp.src, stp.scr, out)
    step_us = {}
    for diag_on in (False, True):
        loop_step(y0, Q[:5], *args, diag_on)
        t0 = time.perf_counter()
        loop_step(y0, Q, *args, diag_on)
        step_us[diag_on] = 1e6 * (time.perf_counter() - t0) / reps
    QF, QM, Jp, cA, Mp, _ = stp.aero
    q = y0[13 : 13 + n].copy()
    targs = (q, stp.rho, stp.tab, QF, QM, Jp, Mp, stp.scr.tws)
    loop_table(5, *targs)
    t0 = time.perf_counter()
    loop_table(reps, *targs)
    table_us = 1e6 * (time.perf_counter() - t0) / reps
    y = y0.copy()
    y[13 + n : 13 + 2 * n] = 0.1  # morph rates: the moving-shape right-hand side
    ydot = np.empty_like(y)
    rargs = (y, Q[0], fp.act, fp.thrust, fp.mass, stp.aero, fp.env, fp.cache, stp.scr.ws, ydot)
    loop_rhs(5, *rargs)
    t0 = time.perf_counter()
    loop_rhs(reps, *rargs)
    rhs_us = 1e6 * (time.perf_counter() - t0) / reps
    d = np.zeros((10, 3))
    stp.step_diag(y0.copy(), Q[0], 0.5, u.substeps, d, False)
    t0 = time.perf_counter()
    for k in range(reps):
        stp.step_diag(y0.copy(), Q[k], 0.5, u.substeps, d, False)
    call_us = 1e6 * (time.perf_counter() - t0) / reps
    # the env's one compiled call, returning at its action check (a non-finite action):
    # what calling it from Python costs before any arithmetic (its ~60 array arguments
    # are type-checked and unboxed at every call)
    na = u._na
    buf = np.empty(na + n + 1)
    bad = np.full(na, np.nan)
    u._fused_call(bad, buf[:na], buf[na:], 1)
    t0 = time.perf_counter()
    for _ in range(reps):
        u._fused_call(bad, buf[:na], buf[na:], 1)
    dispatch_us = 1e6 * (time.perf_counter() - t0) / reps
    m = u.substeps
    env.close()
    return {
        "fused_call_dispatch_us": dispatch_us,
        "table_eval_us": table_us,
        "rhs_moving_us": rhs_us,
        "compiled_step_us": step_us[False],
        "compiled_step_diagnostics_us": step_us[True],
        "table_share_of_step": m * table_us / step_us[False],
        "rhs_share_of_step": 4 * m * rhs_us / step_us[False],
        "call_from_python_us": call_us,
        "call_overhead_us": call_us - step_us[False],
    }


def env_python_overhead(steps: int, seed: int) -> dict:
    """The env's own Python per step (CPU time, best of 7 blocks).

    The one compiled call of the step (``_fused_call``: actuators, RK4, diagnostics,
    observation, reward terms and termination checks) is replaced by a stub that
    reports a step gone well, so that nothing but the env's Python is timed: the
    argument checks, the bookkeeping and the info dict. At default settings, then
    with ``step_diagnostics=True`` (the diagnostics' ten info entries); the bare env
    (no wrappers), and through gym.make's wrappers."""
    out = {}
    for label, wrapped, diag in (("bare", False, False), ("gym_make", True, False),
                                 ("bare_diagnostics", False, True)):  # fmt: skip
        env = gym.make("MorphingGullWing-v0", step_diagnostics=diag)
        u = env.unwrapped
        stepper = env if wrapped else u
        env.reset(seed=seed)
        stepper.step(np.zeros(5, np.float32))
        if not u._fuse:
            raise RuntimeError("the default env is expected to take the fused compiled step")
        done = (0, u.substeps, 0, 1.0)  # status, substeps, termination, reward
        u._fused_call = lambda a_in, a, cmd, k, u=u, d=done: (*d, u._t + u.dt, 0.0, 0.0)
        rng = np.random.default_rng(seed)
        acts = rng.uniform(-1, 1, (steps, 5)).astype(np.float32)
        pend = gym.make("Pendulum-v1").unwrapped
        pend.reset(seed=seed)
        pa = np.array([0.5], np.float32)
        best, best_p = np.inf, np.inf
        # blocks of the env and of Pendulum-v1 interleaved: on a shared machine the load
        # changes from second to second, and the ratio is the robust figure
        for _ in range(7):
            env.reset(seed=seed)
            t0 = time.process_time()
            for a in acts:
                stepper.step(a)
            best = min(best, (time.process_time() - t0) / steps)
            t0 = time.process_time()
            for _ in range(steps):
                pend.step(pa)
            best_p = min(best_p, (time.process_time() - t0) / steps)
        out[label] = 1e6 * best
        out[f"pendulum_us_{label}"] = 1e6 * best_p
    # the stub's own cost (a lambda call building a tuple) is in the figure: subtract it
    stub = np.inf
    f = u._fused_call
    for _ in range(7):
        t0 = time.process_time()
        for _ in range(steps):
            f(None, None, None, 0)
        stub = min(stub, 1e6 * (time.process_time() - t0) / steps)
    out["stub_us"] = stub
    out["env_python_us"] = out["bare"] - stub
    out["env_python_via_gym_make_us"] = out["gym_make"] - stub
    out["env_python_diagnostics_us"] = out["bare_diagnostics"] - stub
    out["env_python_in_pendulum_steps"] = out["env_python_us"] / out["pendulum_us_bare"]
    return out


_START = """
import time
t0 = time.perf_counter()
import gymnasium as gym
import numpy as np
import morphgym
env = gym.make("MorphingGullWing-v0")
env.reset(seed=0)
env.step(np.full(5, 0.3, np.float32))
print(time.perf_counter() - t0)
"""

_WORKERS = """
import time
t0 = time.perf_counter()
import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv
venv = make_vec_env("morphgym:MorphingGullWing-v0", n_envs={n}, vec_env_cls=SubprocVecEnv)
venv.reset()
venv.step(np.full(({n}, 5), 0.3, np.float32))
venv.close()
print(time.perf_counter() - t0)
"""


def _run(code, env):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if r.returncode:
        raise RuntimeError(f"cold-start run failed:\n{r.stderr[-3000:]}")
    return r


def cold_start(workers: int) -> dict:
    """First gym.make + reset + step in a new process on empty numba and morphgym caches
    (cold: the kernels compile, on two CPUs in two processes; the default aircraft's aero
    table is the package's bundled one, as on a fresh install), then again (warm); then
    ``workers`` SubprocVecEnv workers started together on other empty caches, counting
    the compile notices (the file lock makes it one)."""
    import os
    import tempfile

    out = {}
    with tempfile.TemporaryDirectory() as d, tempfile.TemporaryDirectory() as m:
        env = dict(os.environ, NUMBA_CACHE_DIR=d, MORPHGYM_CACHE_DIR=m)
        for label in ("cold_s", "warm_s"):
            r = _run(_START, env)
            out[label] = float(r.stdout.split()[-1])
            out[label.replace("_s", "_notice")] = "compiling" in r.stderr
            print(label, out[label], flush=True)
    out["caches"] = "numba and morphgym (aero table) both empty; the bundled table used"
    with tempfile.TemporaryDirectory() as d, tempfile.TemporaryDirectory() as m:
        env = dict(os.environ, NUMBA_CACHE_DIR=d, MORPHGYM_CACHE_DIR=m)
        r = _run(_WORKERS.format(n=workers), env)
        out[f"cold_{workers}_workers_s"] = float(r.stdout.split()[-1])
        out[f"cold_{workers}_workers_notices"] = r.stderr.count("morphgym: compiling")
    return out


def run_exact_aero(steps: int, seed: int) -> dict:
    """The single env with exact lattice bases (``aero="exact"``: bases built at knots
    along the moving shape, through sim.step) instead of the table: steps/s, wall and
    CPU."""
    env = gym.make("MorphingGullWing-v0", aero="exact")
    env.reset(seed=seed)
    sim = env.unwrapped.sim
    rng = np.random.default_rng(seed)
    b0 = sim.fast.n_basis_builds
    wall, cpu, _ = _random_steps(env, rng, steps)
    out = {"steps_per_s": steps / wall, "steps_per_cpu_s": steps / cpu,
           "basis_builds_per_step": (sim.fast.n_basis_builds - b0) / steps}  # fmt: skip
    env.close()
    return out


def _rss_mb() -> float:
    """This process's resident set size now (Linux /proc; else the peak, from
    getrusage)."""
    try:
        with open("/proc/self/statm") as fh:
            pages = int(fh.read().split()[1])
        import os

        return pages * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def run_memory(steps: int, seed: int) -> dict:
    """:func:`memory_child` in a fresh process (this one holds every other bench's
    envs and compiled loops)."""
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, __file__, "--memory-child", str(steps), "--seed", str(seed)],
        capture_output=True, text=True,
    )  # fmt: skip
    if r.returncode:
        raise RuntimeError(f"memory run failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def memory_child(steps: int, seed: int, every: int = 100_000) -> dict:
    """Resident memory of one env process over ``steps`` random-action steps (default
    settings, resets included), sampled every ``every`` steps."""
    env = gym.make("MorphingGullWing-v0")
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    samples = [(0, _rss_mb())]
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        _, _, te, tr, _ = env.step(rng.uniform(-1.0, 1.0, 5).astype(np.float32))
        if te or tr:
            env.reset()
        if k % every == 0:
            samples.append((k, _rss_mb()))
    wall = time.perf_counter() - t0
    env.close()
    mb = [m for _, m in samples]
    base = mb[1] if len(mb) > 2 else mb[0]  # after the first block: caches warm
    return {"steps": steps, "rss_mb": samples, "rss_first_mb": mb[0], "rss_last_mb": mb[-1],
            "rss_max_mb": max(mb), "growth_after_first_sample_mb": mb[-1] - base,
            "steps_per_s": steps / wall}  # fmt: skip


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    # 5000 steps of one env (~1 s) and 312 vector steps of 64 (20k env steps): shorter
    # runs sit in one second of a shared machine's load and in the first episodes
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument(
        "--rounds",
        type=int,
        default=5,
        help="rounds in turn of the headline loops (each STEPS / ROUNDS steps)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--cold", type=int, default=0, metavar="WORKERS",
                    help="also time a cold and a warm start, and WORKERS SubprocVecEnv "
                    "workers started together on a cold cache")  # fmt: skip
    ap.add_argument("--memory", type=int, default=0, metavar="STEPS",
                    help="also sample this process's resident memory over STEPS random-action "
                    "steps of one env (the issue's figure: 1000000)")  # fmt: skip
    ap.add_argument("--substep-episodes", type=int, default=3, metavar="N",
                    help="test episodes of the RK4 substeps' error against a 2.5 ms "
                    "reference (the RL recipe's env flown by the shipped PPO policy; needs "
                    "stable-baselines3; 0: skip)")  # fmt: skip
    ap.add_argument("--memory-child", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    for name in ("steps", "rounds", "memory", "cold", "memory_child", "substep_episodes"):
        v = getattr(args, name)
        low = 1 if name in ("steps", "rounds") else 0
        if v < low:
            ap.error(f"--{name.replace('_', '-')} {v}: must be >= {low}")
    if args.memory_child:
        print(json.dumps(memory_child(args.memory_child, args.seed)))
        return None
    # the run's date and the machine's load (1, 5, 15 min) at its start and end: on a
    # shared machine the figures are readable against Pendulum-v1 in the same rounds
    res0 = {"date": time.strftime("%Y-%m-%d", time.gmtime())}
    if hasattr(os, "getloadavg"):
        res0["load_average_start"] = list(os.getloadavg())
    # before the batched loops: after numba's parallel loops its idle worker threads
    # compete with the exact path's LAPACK calls (measured: 13 against 106-200 steps/s)
    res = {**res0, "exact_aero": run_exact_aero(max(20, args.steps // 50), args.seed)}
    res["exact_steps_per_s"] = res["exact_aero"]["steps_per_s"]
    # the headline figures: rounds in turn, nothing timed inside a round's loop
    rd = interleaved(args.steps, args.seed, args.rounds)
    res["default_plain"] = rd["default"]
    res["diagnostics_plain"] = rd["diagnostics"]
    res["batched_64"] = rd["batched_64"]
    res["batched_64_diagnostics"] = rd["batched_64_diagnostics"]
    res["pendulum"] = rd["pendulum"]
    res["rounds"] = rd["rounds"]
    res["steps_per_s"] = rd["default"]["steps_per_s"]
    res["steps_per_cpu_s"] = rd["default"]["steps_per_cpu_s"]
    res["diagnostics_steps_per_s"] = rd["diagnostics"]["steps_per_s"]
    res["batched_steps_per_s"] = rd["batched_64"]["steps_per_s"]
    res["batched_diagnostics_steps_per_s"] = rd["batched_64_diagnostics"]["steps_per_s"]
    res["batched_steps_per_cpu_s"] = rd["batched_64"]["steps_per_cpu_s"]
    res["pendulum_steps_per_s"] = rd["pendulum"]["steps_per_s"]
    res["pendulum_steps_per_cpu_s"] = rd["pendulum"]["steps_per_cpu_s"]
    # beside jsbgym: simulated seconds per second (steps/s x control period)
    res["peers"] = rd["peers"]
    res["sim_s_per_s"] = rd["peers"]["ours_v0_default"]["sim_s_per_s"]
    res["sim_s_per_s_ratio_to_jsbgym"] = rd["peers"]["ours_v0_default"].get(
        "sim_s_per_s_ratio_to_jsbgym"
    )
    # the split of a step (timed inside the loop), then inside the compiled call
    res["default"] = run_env(args.steps, args.seed)
    res["diagnostics"] = run_env(args.steps, args.seed, step_diagnostics=True)
    res["basis_builds_per_step"] = res["default"]["basis_builds_per_step"]
    res["kernel_split"] = kernel_split(args.seed)
    res["python_overhead"] = env_python_overhead(1000, args.seed)
    res["env_python_us_per_step"] = res["python_overhead"]["env_python_us"]
    print(f"{args.rounds} rounds in turn of each loop below; median round [slowest, fastest] "
          "(all steps / all the time)")  # fmt: skip
    for k, name in (("default_plain", "default"), ("diagnostics_plain", "diagnostics"),
                    ("batched_64", "batched N=64"), ("batched_64_diagnostics", "batched diag"),
                    ("pendulum", "Pendulum-v1")):  # fmt: skip
        r = res[k]
        print(f"{name:15s} {r['steps_per_s']:7.0f} steps/s [{r['min_steps_per_s']:.0f}, "
              f"{r['max_steps_per_s']:.0f}] ({r['overall_steps_per_s']:.0f}); "
              f"{r['steps_per_cpu_s']:.0f} per CPU s, {r['steps']} steps")  # fmt: skip
    print(
        f"exact-basis aero {res['exact_steps_per_s']:.0f} steps/s "
        f"({res['exact_aero']['steps_per_cpu_s']:.0f} per CPU s, "
        f"{res['exact_aero']['basis_builds_per_step']:.2f} bases/step)"
    )
    print_peers(res["peers"])
    for k in ("default", "diagnostics"):
        r = res[k]
        print(
            f"{k + ' split':15s} {r['steps_per_s']:6.0f} steps/s "
            f"({r['steps_per_cpu_s']:.0f} per CPU s) "
            f"{r['us_per_step']:6.0f} us/step: physics call {r['physics_call_us']:.0f} us "
            f"({100 * r['share_physics_call']:.0f}%, aero {r['fast_aero']}, lattice "
            f"{100 * r['share_lattice']:.1f}%), Python outside {r['python_outside_us']:.0f} us "
            f"({100 * r['share_python_outside']:.0f}%); bases/step "
            f"{r['basis_builds_per_step']:.2f}"
        )
    ks = res["kernel_split"]
    print(
        f"compiled step    {ks['compiled_step_us']:.0f} us inside numba "
        f"({ks['compiled_step_diagnostics_us']:.0f} us with the diagnostics): table evaluation "
        f"{ks['table_eval_us']:.1f} us x substeps = {100 * ks['table_share_of_step']:.0f}%, "
        f"EOM right-hand side {ks['rhs_moving_us']:.1f} us x 4 substeps = "
        f"{100 * ks['rhs_share_of_step']:.0f}%; called from Python {ks['call_from_python_us']:.0f}"
        f" us (argument unboxing {ks['call_overhead_us']:.0f} us); the env's one call "
        f"returning at once {ks['fused_call_dispatch_us']:.1f} us"
    )
    po = res["python_overhead"]
    print(
        f"env's own Python around the physics call: {po['env_python_us']:.1f} us/step "
        f"({po['env_python_via_gym_make_us']:.1f} us through gym.make's wrappers, "
        f"{po['env_python_diagnostics_us']:.1f} us with step_diagnostics=True); "
        f"a bare Pendulum-v1 step {po['pendulum_us_bare']:.1f} us in the same run "
        f"(ratio {po['env_python_in_pendulum_steps']:.2f})"
    )
    if args.substep_episodes:
        se = substep_errors(args.substep_episodes)
        if se is not None:
            res["substep_errors"] = se
            print_substep_errors(se)
    if args.memory:
        res["memory"] = m = run_memory(args.memory, args.seed)
        print(
            f"memory          {m['rss_first_mb']:.0f} MB at the start, {m['rss_last_mb']:.0f} MB "
            f"after {m['steps']} steps (max {m['rss_max_mb']:.0f} MB; growth after the first "
            f"sample {m['growth_after_first_sample_mb']:+.1f} MB) at "
            f"{m['steps_per_s']:.0f} steps/s"
        )
    if args.cold:
        res["cold_start"] = cold_start(args.cold)
        print("cold start:", res["cold_start"])
    if hasattr(os, "getloadavg"):
        res["load_average_end"] = list(os.getloadavg())
        print("load average (1, 5, 15 min): start {}, end {}".format(
            *(", ".join(f"{x:.2f}" for x in res[k])
              for k in ("load_average_start", "load_average_end"))))  # fmt: skip
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=2))
    return res


if __name__ == "__main__":
    main()
