"""The cost of one SAC (or TQC) gradient step on this CPU, by network size.

SAC's training speed on a CPU is set by its updates, not by the env: this times
``SAC.train`` (SB3, one torch thread) on a replay buffer filled from a stand-in env with
MorphingGullWing-v1's observation and action spaces, for each ``--arch``, and prints the
milliseconds per gradient step and the minutes the updates of a run of the YAML's
settings would take (``n_timesteps / n_envs * gradient_steps`` steps, train_freq 1).

    python bench/sac_update.py [--arch 256,256 128,128] [--batch 256] [--steps 300]
                               [--algo sac|tqc] [--n-quantiles N]

Run it on a quiet machine; Pendulum-v1's SAC update (3 dims in, 1 out) is the yardstick.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the repository's agents/


class _Spaces(gym.Env):
    """Random observations in the given spaces: only the replay buffer's shapes matter."""

    def __init__(self, observation_space, action_space):
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def ms_per_update(env, arch, batch, steps, algo="sac", n_quantiles=None) -> float:
    """Milliseconds per gradient step of SB3's SAC (or sb3-contrib's TQC with
    ``n_quantiles`` per critic) of hidden layers ``arch`` at ``batch`` on ``env``."""
    from agents.files import algo_class

    pk = dict(net_arch=list(arch))
    if algo == "tqc" and n_quantiles is not None:
        pk["n_quantiles"] = n_quantiles
    model = algo_class(algo)("MlpPolicy", env, batch_size=batch, learning_starts=0,
                             buffer_size=20_000, policy_kwargs=pk, seed=0,
                             device="cpu")  # fmt: skip
    model.learn(2_000)  # fills the buffer (and runs 2,000 updates to warm torch up)
    t0 = time.perf_counter()
    model.train(gradient_steps=steps, batch_size=batch)
    return (time.perf_counter() - t0) / steps * 1e3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arch", nargs="+", default=["256,256", "128,128"],
                    help="hidden layer sizes, comma separated, one network per item")  # fmt: skip
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--steps", type=int, default=300, help="gradient steps timed")
    ap.add_argument("--env", default="MorphingGullWing-v1")
    ap.add_argument("--algo", choices=("sac", "tqc"), default="sac",
                    help="tqc: sb3-contrib's TQC (agents/hyperparams/tqc.yml)")  # fmt: skip
    ap.add_argument("--n-quantiles", type=int, default=None,
                    help="--algo tqc: quantiles per critic (default: the YAML's)")  # fmt: skip
    args = ap.parse_args(argv)
    if args.n_quantiles is not None and (args.algo != "tqc" or args.n_quantiles < 1):
        ap.error(f"--n-quantiles {args.n_quantiles}: with --algo tqc, and >= 1")
    import torch

    import morphgym  # noqa: F401  (registers the envs)

    torch.set_num_threads(1)
    cfg = yaml.safe_load((ROOT / f"agents/hyperparams/{args.algo}.yml").read_text())[args.env]
    nq = args.n_quantiles
    if args.algo == "tqc" and nq is None:  # the YAML's policy_kwargs string (rl-zoo form)
        nq = eval(cfg["policy_kwargs"], {"dict": dict}).get("n_quantiles")  # noqa: S307
    env = gym.make(args.env, **cfg.get("env_kwargs", {}))
    stand_in = _Spaces(env.observation_space, env.action_space)
    env.close()
    updates = cfg["n_timesteps"] / cfg["n_envs"] * cfg["gradient_steps"] / cfg["train_freq"]
    print(f"{args.env}: obs {stand_in.observation_space.shape}, action "
          f"{stand_in.action_space.shape}; the YAML's run makes {updates:,.0f} updates; "
          f"load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    pend = gym.make("Pendulum-v1")
    archs = []
    for arch_s in args.arch:
        try:
            archs.append([int(a) for a in arch_s.split(",")])
        except ValueError:
            ap.error(f"--arch {arch_s!r}: expected layer sizes like 256,256")
        if min(archs[-1]) < 1:
            ap.error(f"--arch {arch_s!r}: layer sizes must be >= 1")
    what = args.algo.upper() + (f", {nq} quantiles per critic" if args.algo == "tqc" else "")
    print(f"{what}; Pendulum-v1 with the same algorithm and network beside it")
    for arch in archs:
        ms = ms_per_update(stand_in, arch, args.batch, args.steps, args.algo, nq)
        ref = ms_per_update(pend, arch, args.batch, args.steps, args.algo, nq)
        print(f"  net {arch}: {ms:6.2f} ms per update (Pendulum-v1 {ref:6.2f}, ratio "
              f"{ms / ref:.2f}); the run's updates {updates * ms / 6e4:5.1f} min")  # fmt: skip
    return 0


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    raise SystemExit(main())
