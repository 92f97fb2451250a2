"""stable-baselines3 ``VecEnv`` adapter of the batched MorphingGullWing-v0
(:mod:`morphgym.envs.vector`); needs the ``train`` extra (stable-baselines3)."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from morphgym.envs.vector import MorphingGullWingVectorEnv


class SB3VecEnv(VecEnv):
    """stable-baselines3 ``VecEnv`` over :class:`MorphingGullWingVectorEnv` (same-step reset).

    As SB3's own VecEnvs: when an episode ends the returned observation is the
    reset one, ``info["terminal_observation"]`` is the last observation and
    ``info["TimeLimit.truncated"]`` is True for a time-limit end that is not a
    termination; infos are a list of the sub-envs' own dicts; ``seed(s)`` then
    ``reset()`` seeds sub-env i with s + i.

    Args:
        num_envs: N. **env_kwargs: the single env's keyword arguments
            (``max_episode_steps`` as in :class:`MorphingGullWingVectorEnv`).
    """

    def __init__(self, num_envs: int = 1, **env_kwargs):
        self.venv = MorphingGullWingVectorEnv(num_envs, autoreset_mode="same_step", **env_kwargs)
        self.venv.batch_infos = False  # SB3 takes the per-env dicts
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        self._actions = None

    def reset(self):
        seeds = list(self._seeds) if any(s is not None for s in self._seeds) else None
        opts = self._options if any(self._options) else None
        if opts is not None and len({repr(o) for o in opts}) > 1:
            raise ValueError("SB3VecEnv: per-env reset options differ; allowed: one for all")
        obs, _ = self.venv.reset(seed=seeds, options=None if opts is None else opts[0])
        self.reset_infos = [dict(i) for i in self.venv.env_infos]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions):
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rew, term, trunc, _ = self.venv.step(self._actions)
        infos = []
        for i in range(self.num_envs):
            if term[i] or trunc[i]:
                info = dict(self.venv.final_infos[i])
                info["terminal_observation"] = self.venv.final_obs[i]
                self.reset_infos[i] = dict(self.venv.env_infos[i])
            else:
                info = dict(self.venv.env_infos[i])
            info["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            infos.append(info)
        return obs, rew.astype(np.float32), term | trunc, infos

    def close(self):
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.venv.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        for i in self._get_indices(indices):
            setattr(self.venv.envs[i], attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return [
            getattr(self.venv.envs[i], method_name)(*method_args, **method_kwargs)
            for i in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        raise NotImplementedError("SB3VecEnv does not render")


__all__ = ["SB3VecEnv"]
