"""How much a SAC run's critic prices one step's action, against how much its
deterministic action changes from step to step (docs/rl.md, "SAC's command jitter").

Flies one seeded episode with the run's deterministic policy (its own env kwargs and
frozen VecNormalize statistics) and prints, over the visited states, the median norm of
the critic's action gradient dQ/da (the minimum of the twin critics) at the policy's
action, the mean |Q|, their ratio, and the median change of the action between
consecutive steps (over the episode and over its last 50 steps).

Example::

    python scripts/critic_action_gradient.py runs/sac_te8_s0 --seed 100000
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a train.py SAC run directory (model.zip, vecnormalize.pkl)")
    ap.add_argument("--seed", type=int, default=100000, help="the episode's reset seed")
    a = ap.parse_args(argv)

    import gymnasium as gym
    import torch
    import yaml
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import morphgym  # noqa: F401  (registers the envs)

    with open(os.path.join(a.run, "config.yml")) as f:
        cfg = yaml.safe_load(f)
    venv = DummyVecEnv([lambda: gym.make(cfg["env_id"], **cfg["env_kwargs"])])
    venv = VecNormalize.load(os.path.join(a.run, "vecnormalize.pkl"), venv)
    venv.training, venv.norm_reward = False, False
    model = SAC.load(os.path.join(a.run, "model.zip"), device="cpu")
    venv.seed(a.seed)
    obs, seen = venv.reset(), []
    while True:
        seen.append(obs[0].copy())
        obs, _, done, _ = venv.step(model.predict(obs, deterministic=True)[0])
        if done[0]:
            break
    o = torch.as_tensor(np.array(seen))
    with torch.no_grad():
        act = torch.tanh(model.actor.get_action_dist_params(o)[0])
    act.requires_grad_(True)
    q = torch.min(torch.cat(model.critic(o, act), dim=1), dim=1)[0]
    q_abs = float(q.detach().abs().mean())
    (grad,) = torch.autograd.grad(q.sum(), act)
    g = grad.norm(dim=1)
    step = (act[1:] - act[:-1]).detach().norm(dim=1)
    out = {
        "steps": len(seen),
        "dQ_da_median": float(g.median()),
        "mean_abs_Q": q_abs,
        "ratio_median": float(g.median()) / q_abs,
        "action_change_median": float(step.median()),
        "action_change_last50_median": float(step[-50:].median()),
    }
    for k, v in out.items():
        print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")
    return out


if __name__ == "__main__":
    main()
