"""Stable-Baselines3 helpers: the env factory, VecNormalize and training callbacks.

Everything here uses the env through its public API (``gym.make`` and its
``info`` keys), so that it works unchanged on a single env, SB3's vector envs
and the env's own batched vector env.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

import morphgym  # noqa: F401  (registers MorphingGullWing-v0)
from agents.metrics import EpisodeOutcome, EpisodeTracker

ENV_ID = "MorphingGullWing-v0"
# what SB3's Monitor writes per episode beside return and length
MONITOR_KEYS = ("is_success",)


class ScaleAction(gym.ActionWrapper):
    """The agent's action times ``scale`` (per channel or one number) before the env.

    A unit env action is a 57 deg gull or a 23 deg ruddervon command; the aircraft
    flies on a few degrees (the pid controller's largest antisymmetric gull is
    12 deg). Scaling the learner's [-1, 1] down keeps its exploration noise from
    folding the wings into the stops, so that early episodes survive long enough
    to learn from. The policy then acts in the scaled space: evaluation applies
    the same factor (agents.policies reads it from the run's config).
    """

    def __init__(self, env, scale=0.25):
        super().__init__(env)
        s = np.broadcast_to(np.asarray(scale, np.float64), env.action_space.shape).copy()
        if not np.all(np.isfinite(s)) or np.any(s <= 0) or np.any(s > 1):
            raise ValueError(f"action_scale={scale!r}: must be in (0, 1] per channel")
        self.scale = s
        self.action_space = gym.spaces.Box(-1.0, 1.0, env.action_space.shape, np.float32)

    def action(self, action):
        return (np.clip(np.asarray(action, np.float64), -1, 1) * self.scale).astype(np.float32)


def make_env(
    env_kwargs: dict | None = None,
    seed: int | None = None,
    rank: int = 0,
    monitor_dir: str | None = None,
    env_id: str = ENV_ID,
    action_scale=None,
):
    """A thunk building one Monitor-wrapped env (the SubprocVecEnv/DummyVecEnv form),
    its actions scaled by :class:`ScaleAction` when ``action_scale`` is given.

    Seeds: env ``rank`` is reset once with ``seed + rank`` and draws its later
    episodes from its own generator, as gymnasium's vector envs seed theirs.
    """
    from stable_baselines3.common.monitor import Monitor

    kw = dict(env_kwargs or {})

    def _init():
        env = gym.make(env_id, **kw)
        if action_scale is not None:
            env = ScaleAction(env, action_scale)
        path = None if monitor_dir is None else os.path.join(monitor_dir, str(rank))
        env = Monitor(env, path, info_keywords=MONITOR_KEYS)
        if seed is not None:
            env.reset(seed=seed + rank)
            env.action_space.seed(seed + rank)
        return env

    return _init


def batched_available(env_id: str = ENV_ID) -> bool:
    """True when the env registers its own batched vector env (its vector_entry_point)."""
    spec = gym.spec(env_id)
    return getattr(spec, "vector_entry_point", None) is not None and _sb3_adapter() is not None


def _sb3_adapter():
    """The env package's adapter from its gymnasium VectorEnv to an SB3 VecEnv, if any."""
    for mod, name in (("morphgym.envs.vector_sb3", "SB3VecEnv"),):
        try:
            m = __import__(mod, fromlist=[name])
        except ImportError:
            continue
        if hasattr(m, name):
            return getattr(m, name)
    return None


def resolve_vec(vec: str, n_envs: int, env_id: str = ENV_ID) -> str:
    """``vec`` with "auto" resolved: the env's own batched env for n_envs > 1 where it
    has one (3-5x SubprocVecEnv's speed), else SubprocVecEnv; DummyVecEnv for one env."""
    if vec != "auto":
        return vec
    if n_envs == 1:
        return "dummy"
    return "batched" if batched_available(env_id) else "subproc"


def make_vec_env(
    n_envs: int = 1,
    env_kwargs: dict | None = None,
    seed: int | None = None,
    vec: str = "auto",
    monitor_dir: str | None = None,
    env_id: str = ENV_ID,
    action_scale=None,
):
    """An SB3 VecEnv of ``n_envs`` envs, each episode monitored, the actions scaled
    by ``action_scale`` (see :class:`ScaleAction`) when given.

    ``vec``: "batched" (the env's own compiled vector env, through its SB3
    adapter ``morphgym.envs.vector_sb3.SB3VecEnv``), "subproc" (SubprocVecEnv, one
    process per env), "dummy" (all in this process) or "auto": batched for n_envs > 1
    when the env id has a batched env (else subproc), dummy for one env.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    if not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs={n_envs!r}: must be an integer >= 1")
    if vec not in ("auto", "batched", "subproc", "dummy"):
        raise ValueError(f"vec={vec!r}; allowed: 'auto', 'batched', 'subproc', 'dummy'")
    vec = resolve_vec(vec, n_envs, env_id)
    if vec == "batched":
        adapter = _sb3_adapter()
        if adapter is None or getattr(gym.spec(env_id), "vector_entry_point", None) is None:
            raise ValueError("vec='batched': this morphgym has no batched vector env yet")
        # the registered version's kwargs (v1's rate limits and criterion) under the
        # caller's, as gym.make gives them to the single env: the adapter builds the class
        spec_kw = dict(getattr(gym.spec(env_id), "kwargs", None) or {})
        sb3 = adapter(n_envs, **{**spec_kw, **dict(env_kwargs or {})})
        if seed is not None:
            sb3.seed(seed)
        path = None if monitor_dir is None else os.path.join(monitor_dir, "vec")
        out = VecMonitor(sb3, path, info_keywords=MONITOR_KEYS)
        return out if action_scale is None else _scaled_vec(out, action_scale)
    fns = [make_env(env_kwargs, seed, i, monitor_dir, env_id, action_scale) for i in range(n_envs)]
    if vec == "subproc":
        from morphgym.warmup import ensure_compiled, env_stages

        kw = env_kwargs or {}  # compile once here, not once per worker
        ensure_compiled(need=env_stages(**{k: kw[k] for k in ("aero", "integrator") if k in kw}))
        return SubprocVecEnv(fns, start_method="forkserver")
    return DummyVecEnv(fns)


def _scaled_vec(venv, scale):
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ScaleVecAction(VecEnvWrapper):
        def __init__(self, v):
            space = v.action_space
            super().__init__(v, action_space=gym.spaces.Box(-1.0, 1.0, space.shape, np.float32))
            self.scale = np.broadcast_to(np.asarray(scale, np.float64), space.shape).copy()

        def step_async(self, actions):
            a = np.clip(np.asarray(actions, np.float64), -1, 1) * self.scale
            self.venv.step_async(a.astype(np.float32))

        def step_wait(self):
            return self.venv.step_wait()

        def reset(self):
            return self.venv.reset()

    return ScaleVecAction(venv)


def normalize(venv, path: str | None = None, training: bool = True, **kwargs):
    """Wrap ``venv`` in VecNormalize, fresh or loaded from ``path``.

    For evaluation (``training=False``) the statistics are frozen and rewards are
    left raw, so that reported returns are the env's own.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    if path is not None:
        from agents.files import load_vecnormalize

        vn = load_vecnormalize(path, venv)  # a damaged or foreign file: one line naming it
    else:
        kw = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "gamma": 0.99}
        kw.update(kwargs)
        vn = VecNormalize(venv, **kw)
    vn.training = training
    if not training:
        vn.norm_reward = False
    return vn


def _callbacks():
    from stable_baselines3.common.callbacks import BaseCallback

    class MorphingLogCallback(BaseCallback):
        """Logs, per finished episode, averaged over the last ``window`` episodes
        (TensorBoard ``morph/*``): success, the termination reasons and the sum of each
        reward term; with ``flight_metrics=True`` also every figure of
        :meth:`~agents.metrics.EpisodeTracker.summary` (heading and bank RMSE, adverse
        roll, peak roll, ...), whose per-step bookkeeping of every env is slow (in a
        profiled 150k-step run with 64 envs 5.2 s, against 9.8 s for the batched env's
        compiled step; train.py ``--flight-metrics``)."""

        def __init__(self, window: int = 20, verbose: int = 0, flight_metrics: bool = False):
            super().__init__(verbose)
            self.window = window
            self.flight_metrics = flight_metrics
            # each env's episode so far: every flight figure, or the outcome alone
            self.tracker = EpisodeTracker if flight_metrics else EpisodeOutcome
            self.trackers: list[EpisodeOutcome] = []
            self.done: list[dict] = []

        def _on_training_start(self) -> None:
            self.trackers = [self.tracker() for _ in range(self.training_env.num_envs)]

        def _on_step(self) -> bool:
            infos: Sequence[dict] = self.locals["infos"]
            dones = self.locals["dones"]
            for i, info in enumerate(infos):
                self.trackers[i].add(info)
                if dones[i]:
                    self.done.append(self.trackers[i].summary())
                    self.trackers[i] = self.tracker()
            if self.done and any(dones):
                last = self.done[-self.window :]
                for key in last[0]:
                    vals = [d[key] for d in last if isinstance(d.get(key), int | float | bool)]
                    vals = [float(v) for v in vals if v is not None and math.isfinite(float(v))]
                    if vals:
                        self.logger.record(f"morph/{key}", float(np.mean(vals)))
                terms = {}
                for d in last:
                    for t in d.get("termination_counts", {}):
                        terms[t] = terms.get(t, 0) + 1
                for t, c in terms.items():
                    self.logger.record(f"morph/termination_{t}", c / len(last))
                for k in last[-1].get("reward_terms", {}):
                    v = [d["reward_terms"].get(k, 0.0) for d in last if "reward_terms" in d]
                    self.logger.record(f"morph/reward_{k}", float(np.mean(v)))
            return True

    return MorphingLogCallback


def __getattr__(name):  # SB3 imported lazily: agents.controllers must not need torch
    if name == "MorphingLogCallback":
        return _callbacks()
    raise AttributeError(name)
