"""bench/train.py's command line and its SB3 ceiling (no timing is asserted: the figures
are printed by the benchmark, never checked here)."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    spec = importlib.util.spec_from_file_location("bench_train", ROOT / "bench" / "train.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_variant_reaches_train_py():
    b = _bench()
    a = argparse.Namespace(algo="ppo", env="MorphingGullWing-v1", vec="batched", timesteps=4000,
                           threads=1, env_threads=2, conf_file=None, n_envs=64,
                           hyperparams=["n_steps=64", "batch_size=1024"])  # fmt: skip
    cmd = b.train_cmd(a, Path("/tmp/x"), "e2e")
    assert cmd[0] == sys.executable and cmd[1].endswith("train.py")
    joined = " ".join(cmd)
    assert "--env-threads 2" in joined and "--n-envs 64" in joined
    assert cmd[-3:] == ["--hyperparams", "n_steps=64", "batch_size=1024"]


def test_null_env_ceiling_runs_the_recipe_on_the_env_spaces():
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    import numpy as np

    b = _bench()
    hp = {"policy": "MlpPolicy", "n_steps": 64, "batch_size": 64, "n_epochs": 1,
          "gamma": 0.99, "n_envs": 2, "env_kwargs": {}}  # fmt: skip
    spaces = (gym.spaces.Box(-np.inf, np.inf, (7,), np.float32),
              gym.spaces.Box(-1.0, 1.0, (2,), np.float32))  # fmt: skip
    rate = b.null_env_ceiling(hp, 2, 800, "ppo", spaces)  # past one 350-step episode
    assert rate > 0.0
