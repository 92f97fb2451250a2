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
    ap.add_argument("run", help="a train.py SAC run directory (its model.zip) or a SAC .zip")
    ap.add_argument("--seed", type=int, default=100000, help="the episode's reset seed")
    a = ap.parse_args(argv)
    path = os.path.join(a.run, "model.zip") if os.path.isdir(a.run) else a.run
    try:
        return report(path, a.seed)
    except ValueError as e:  # a missing or damaged file, or not a SAC model: one line
        raise SystemExit(f"critic_action_gradient.py: {e}") from None


def report(model_path: str, seed: int) -> dict:
    """Fly the episode and print (and return) the figures of the module docstring."""
    import gymnasium as gym
    import torch

    import morphgym  # noqa: F401  (registers the envs)
    from agents.policies import SB3Policy

    probe = SB3Policy(model_path)  # every file checked: a ValueError naming a bad one
    if probe.meta["algo"] != "sac":
        raise ValueError(f"{model_path}: a {probe.meta['algo'].upper()} model; needs SAC")
    env = gym.make(probe.meta.get("env_id", "MorphingGullWing-v1"), **probe.env_kwargs)
    policy = SB3Policy(model_path, env=env)  # checked against the env
    model, vn = policy.model, policy.vn
    obs, _ = env.reset(seed=seed)
    seen, done = [], False
    while not done:
        o = np.asarray(obs, np.float32)
        seen.append(vn.normalize_obs(o[None])[0] if vn is not None else o)
        obs, _, te, tr, _ = env.step(policy(obs))
        done = te or tr
    env.close()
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
