"""train.py's TensorBoard log of finished episodes (agents.sb3.MorphingLogCallback), fed
the infos of real episodes of two envs."""

import math

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.sb3 import MorphingLogCallback  # noqa: E402
from morphgym.registry import ENV_ID_V1  # noqa: E402

SHORT = {"task": "hold", "episode_s": 2.0, "success_hold_s": 1.0}


class _Logger:
    def __init__(self):
        self.values = {}

    def record(self, key, value):
        self.values[key] = value


class _Model:
    def __init__(self, n):
        self.logger = _Logger()
        self.num_timesteps = 0
        self._env = type("Env", (), {"num_envs": n})()

    def get_env(self):
        return self._env


def _episodes(n_envs=2, steps=110):
    """Per step, the infos and dones of n_envs envs flying zero actions (then resetting),
    and each env's reward-term sums over its first episode."""
    envs = [gym.make(ENV_ID_V1, **SHORT) for _ in range(n_envs)]
    for i, e in enumerate(envs):
        e.reset(seed=10 + i)
    first = [dict() for _ in envs]
    ended = [False] * n_envs
    out = []
    for _ in range(steps):
        infos, dones = [], []
        for i, e in enumerate(envs):
            _, _, term, trunc, info = e.step(np.zeros(e.action_space.shape, np.float32))
            if not ended[i]:
                for k, v in info["reward_terms"].items():
                    first[i][k] = first[i].get(k, 0.0) + v
            done = term or trunc
            ended[i] |= done
            infos.append(info)
            dones.append(done)
            if done:
                e.reset()
        out.append((infos, np.array(dones)))
    return out, first


@pytest.mark.parametrize("flight_metrics", [False, True])
def test_log_callback_records_success_terminations_and_reward_terms(flight_metrics):
    steps, first = _episodes()
    cb = MorphingLogCallback(window=1, flight_metrics=flight_metrics)
    model = _Model(2)
    cb.init_callback(model)
    cb.on_training_start(locals_={}, globals_={})
    for infos, dones in steps:
        cb.locals = {"infos": infos, "dones": dones}
        cb._on_step()
        if dones.any():
            break
    vals = model.logger.values
    # an env's first episode ended (2 s at 50 Hz: 100 steps, or a termination)
    assert len(cb.done) >= 1
    i = int(np.flatnonzero(dones)[-1])
    assert cb.done[-1]["success"] == bool(infos[i]["is_success"])
    assert vals["morph/success"] == float(infos[i]["is_success"])
    term = infos[i].get("termination")
    if term:
        assert vals[f"morph/termination_{term}"] == 1.0
    for k, v in first[i].items():
        assert vals[f"morph/reward_{k}"] == pytest.approx(v, rel=1e-12, abs=1e-12)
    # the flight figures only with flight_metrics
    assert ("morph/heading_rmse_deg" in vals) == flight_metrics
    if flight_metrics:
        assert math.isfinite(vals["morph/heading_rmse_deg"])
