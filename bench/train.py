"""Training throughput of ``train.py`` end to end, and where its time goes.

    python bench/train.py [--algo ppo] [--env MorphingGullWing-v1] [--timesteps N]
                          [--vec batched] [--json FILE] [--conf-file YAML]
                          [--n-envs N] [--hyperparams K=V ...] [--threads T]
                          [--env-threads E]

1. **End to end:** ``train.py`` runs in a subprocess with the shipped recipe (the YAML
   entry of the env id) for ``--timesteps`` env steps, with its usual checkpoints and
   evaluations at train.py's defaults scaled to the run, and its own ``timing.yml`` gives
   the env steps per second of ``model.learn`` (set-up and compilation excluded).
2. **Where the time goes:** the same command under ``cProfile``; the profile's cumulative
   times are split into the env (the vector env's ``step_wait`` below the SB3 wrappers),
   the SB3 vector wrappers (VecNormalize, VecMonitor), the policy's forward passes during
   the rollouts (with SB3's rollout bookkeeping), the updates (``train``), the callbacks
   (checkpoints and the episode log; this run has no evaluations, whose env steps would
   count twice) and the logger's dumps. The
   profiler slows Python-heavy parts more than compiled ones, so the shares are read
   beside the unprofiled figure, not multiplied by it.
3. **Yardstick:** SB3 PPO on gymnasium's Pendulum-v1 with the same hyperparameters and
   number of envs (DummyVecEnv), timed in the same run, so that a figure taken on a busy
   machine can be read as a ratio. **SB3's ceiling:** the same hyperparameters on a vector
   env of the env's spaces that costs nothing (under VecNormalize and VecMonitor): no
   env, however fast, takes the recipe past it.

Run it on a quiet machine: on 2 cores a second job halves every figure.
"""

from __future__ import annotations

import argparse
import json
import os
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from agents.files import ALGOS  # noqa: E402  (the repository's agents/, on the path above)

# (label, file suffix, function name): profile rows whose cumulative time is a category
CATEGORIES = (
    ("env", "vector_sb3.py", "step_wait"),
    ("vec wrappers", "vec_normalize.py", "step_wait"),
    ("policy forward", "on_policy_algorithm.py", "collect_rollouts"),
    ("update", "ppo.py", "train"),
    ("update", "sac.py", "train"),
    ("callbacks", "callbacks.py", "on_step"),
    ("logging", "logger.py", "dump"),
    ("learn", "on_policy_algorithm.py", "learn"),
    ("learn", "off_policy_algorithm.py", "learn"),
)


def train_cmd(a, run_dir: Path, name: str) -> list[str]:
    cmd = [sys.executable, str(ROOT / "train.py"), "--algo", a.algo, "--env", a.env,
           "--vec", a.vec, "--timesteps", str(a.timesteps), "--seed", "0",
           "--log-dir", str(run_dir), "--run-name", name, "--no-progress",
           "--threads", str(a.threads), "--env-threads", str(a.env_threads),
           "--eval-freq", str(max(a.timesteps // 4, 1)),
           "--save-freq", str(max(a.timesteps // 4, 1))]  # fmt: skip
    if a.conf_file:
        cmd += ["--conf-file", a.conf_file]
    if a.n_envs:
        cmd += ["--n-envs", str(a.n_envs)]
    if a.hyperparams:
        cmd += ["--hyperparams", *a.hyperparams]
    return cmd


def _cum(stats: pstats.Stats, suffix: str, func: str) -> float:
    total = 0.0
    for (file, _, fn), (_, _, _, ct, _) in stats.stats.items():
        if fn == func and file.endswith(suffix):
            total += ct
    return total


def breakdown(prof_path: str) -> dict:
    """Seconds per category of the profile (see CATEGORIES); exclusive of one another."""
    st = pstats.Stats(prof_path)
    c = {}
    for label, suffix, fn in CATEGORIES:
        c[label] = c.get(label, 0.0) + _cum(st, suffix, fn)
    # nested calls: collect_rollouts holds the env and wrapper steps and the callbacks'
    # per-step calls; VecNormalize's step_wait holds VecMonitor's and the env's
    learn = c.pop("learn")
    wrappers = max(c["vec wrappers"] - c["env"], 0.0)
    callbacks_in_rollout = c["callbacks"]
    forward = max(c["policy forward"] - c["vec wrappers"] - callbacks_in_rollout, 0.0)
    out = {
        "env": c["env"],
        "vec wrappers": wrappers,
        "policy forward and rollout bookkeeping": forward,
        "update": c["update"],
        "callbacks (checkpoints, evaluations, episode log)": callbacks_in_rollout,
        "logger dumps": c["logging"],
    }
    out["other"] = max(learn - sum(out.values()), 0.0)
    out["learn (profiled)"] = learn
    return out


def _sb3_model(hp: dict, venv, algo: str):
    """SB3's model of the recipe's hyperparameters (the zoo's string forms evaluated) on
    venv, on one torch thread."""
    import torch

    from agents.files import algo_class

    torch.set_num_threads(1)
    skip = ("policy", "n_timesteps", "normalize", "env_kwargs", "n_envs", "env_wrapper")
    kw = {k: v for k, v in hp.items() if k not in skip}
    if isinstance(kw.get("policy_kwargs"), str):
        kw["policy_kwargs"] = eval(kw["policy_kwargs"])  # the zoo's string form  # noqa: S307
    return algo_class(algo)(hp.get("policy", "MlpPolicy"), venv, seed=0, device="cpu", **kw)


def _steps_per_s(model, steps: int) -> float:
    t0 = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - t0)


def pendulum_yardstick(hp: dict, n_envs: int, steps: int, algo: str) -> float:
    """Env steps per second of SB3 on Pendulum-v1 with the recipe's hyperparameters."""
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("Pendulum-v1", n_envs=n_envs, seed=0)
    return _steps_per_s(_sb3_model(hp, venv, algo), steps)


def null_env_ceiling(hp: dict, n_envs: int, steps: int, algo: str, spaces) -> float:
    """Env steps per second of SB3 with the recipe's hyperparameters on a vector env of
    the env's spaces that costs nothing (random observations, unit rewards, 350-step
    episodes), under VecNormalize as train.py wraps it: SB3's own ceiling for the
    recipe on this machine, whatever the env costs."""
    import numpy as np
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

    obs_space, act_space = spaces

    class NullVecEnv(VecEnv):
        def __init__(self):
            super().__init__(n_envs, obs_space, act_space)
            self.rng = np.random.default_rng(0)
            self.t = np.zeros(n_envs, dtype=int)

        def _obs(self):
            return self.rng.standard_normal((n_envs, *obs_space.shape)).astype(np.float32)

        def reset(self):
            return self._obs()

        def step_async(self, actions):
            pass

        def step_wait(self):
            self.t += 1
            done = self.t >= 350
            self.t[done] = 0
            obs = self._obs()
            infos = [{} for _ in range(n_envs)]
            for i in np.flatnonzero(done):
                infos[i] = {"terminal_observation": obs[i], "TimeLimit.truncated": True}
            return obs, np.ones(n_envs, np.float32), done, infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            return [None] * n_envs

        def set_attr(self, attr_name, value, indices=None):
            pass

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * n_envs

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * n_envs

    venv = VecNormalize(VecMonitor(NullVecEnv()), gamma=float(hp.get("gamma", 0.99)))
    return _steps_per_s(_sb3_model(hp, venv, algo), steps)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=ALGOS, default="ppo")
    p.add_argument("--env", default="MorphingGullWing-v1")
    p.add_argument("--vec", default="batched", choices=("batched", "subproc", "dummy", "auto"))
    p.add_argument("--timesteps", type=int, default=300_000)
    p.add_argument("--conf-file", default=None, help="default: agents/hyperparams/{algo}.yml")
    p.add_argument("--n-envs", type=int, default=None, help="train.py --n-envs (a variant)")
    p.add_argument(
        "--hyperparams",
        nargs="*",
        metavar="KEY=VALUE",
        default=None,
        help="train.py --hyperparams (a variant of the recipe)",
    )
    p.add_argument("--threads", type=int, default=1, help="train.py --threads (torch)")
    p.add_argument("--env-threads", type=int, default=1,
                   help="train.py --env-threads (the batched env's numba threads; 2 on an "
                   "idle 2-core machine)")  # fmt: skip
    p.add_argument("--no-profile", action="store_true", help="skip the profiled run")
    p.add_argument("--no-yardstick", action="store_true", help="skip Pendulum-v1")
    p.add_argument("--json", default=None, help="write the figures here")
    a = p.parse_args(argv)
    if a.timesteps < 1000:
        p.error(f"--timesteps {a.timesteps}: must be >= 1000")
    from agents.config import load_hyperparams, parse_kv

    hp = load_hyperparams(a.algo, a.env, a.conf_file)
    hp.update(parse_kv(a.hyperparams, "--hyperparams"))  # train.py's own override
    if a.n_envs:
        hp["n_envs"] = a.n_envs
    tmp = Path(tempfile.mkdtemp(prefix="bench_train_"))
    out: dict = {"algo": a.algo, "env": a.env, "vec": a.vec, "timesteps": a.timesteps,
                 "n_envs": hp.get("n_envs"), "date": time.strftime("%Y-%m-%d %H:%M"),
                 "cpus": os.cpu_count(), "threads": a.threads, "env_threads": a.env_threads,
                 "hyperparams": a.hyperparams,
                 "load_avg_start": os.getloadavg()[0]}  # fmt: skip
    try:
        cmd = train_cmd(a, tmp, "e2e")
        out["command"] = " ".join(cmd[1:])
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        with open(tmp / "e2e" / "timing.yml") as f:
            timing = yaml.safe_load(f)[-1]
        out["steps_per_s"] = timing["steps_per_s"]
        out["wall_s"] = timing["wall_s"]
        print(f"train.py end to end: {timing['steps_per_s']:,.0f} env steps/s "
              f"({timing['steps']} steps in {timing['wall_s']:.1f} s)", flush=True)  # fmt: skip
        if not a.no_profile:
            prof = tmp / "train.prof"
            cmd = train_cmd(a, tmp, "prof") + ["--eval-episodes", "0"]  # no double count
            subprocess.run([cmd[0], "-m", "cProfile", "-o", str(prof), *cmd[1:]], check=True,
                           stdout=subprocess.DEVNULL)  # fmt: skip
            parts = breakdown(str(prof))
            learn = parts.pop("learn (profiled)")
            out["profiled_learn_s"] = learn
            out["breakdown_s"] = parts
            out["breakdown_share"] = {k: v / learn for k, v in parts.items()}
            print(f"where the time goes (profiled, {learn:.1f} s of model.learn):")
            for k, v in parts.items():
                print(f"  {k:<52s} {v:7.2f} s  {v / learn:6.1%}")
        if not a.no_yardstick:
            n = min(a.timesteps, 100_000)
            y = pendulum_yardstick(hp, int(hp.get("n_envs", 1)), n, a.algo)
            out["pendulum_steps_per_s"] = y
            out["ratio_to_pendulum"] = out["steps_per_s"] / y
            print(f"SB3 {a.algo.upper()} on Pendulum-v1, same hyperparameters: {y:,.0f} env "
                  f"steps/s; ratio {out['ratio_to_pendulum']:.2f}")  # fmt: skip
            import gymnasium as gym

            probe = gym.make(a.env, **hp.get("env_kwargs", {}))
            spaces = (probe.observation_space, probe.action_space)
            probe.close()
            c = null_env_ceiling(hp, int(hp.get("n_envs", 1)), n, a.algo, spaces)
            out["null_env_steps_per_s"] = c
            print(f"SB3 {a.algo.upper()} on an env that costs nothing, same hyperparameters: "
                  f"{c:,.0f} env steps/s (SB3's ceiling for the recipe)")  # fmt: skip
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    out["load_avg_end"] = os.getloadavg()[0]
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
