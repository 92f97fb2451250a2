"""Vectorised use (gymnasium and SB3 vector envs), rendering and RecordVideo."""

import gymnasium as gym
import numpy as np
import pytest

import morphgym  # noqa: F401

ID = "MorphingGullWing-v0"
KW = {"episode_s": 0.2, "max_episode_steps": 10, "success_hold_s": 0.1, "task": "hold",
      "turbulence": "light"}  # fmt: skip


def _drive(venv, n, n_envs, n_act):
    rng = np.random.default_rng(0)
    for _ in range(n):
        out = venv.step(rng.uniform(-0.3, 0.3, (n_envs, n_act)).astype(np.float32))
        assert np.all(np.isfinite(out[0]))
    return out


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_vector_envs(mode):
    cls = gym.vector.SyncVectorEnv if mode == "sync" else gym.vector.AsyncVectorEnv
    venv = cls([lambda: gym.make(ID, **KW) for _ in range(2)])
    obs, info = venv.reset(seed=7)
    assert obs.shape == (2, 29) and obs.dtype == np.float32
    # sub-env i is seeded with seed + i: the two start differently
    assert not np.array_equal(obs[0], obs[1])
    obs, r, te, tr, info = _drive(venv, 12, 2, 5)  # crosses the 10-step limit: autoreset
    assert "reward_terms" in info
    venv.close()
    # the same seed in a single env gives the first sub-env's start
    o0, _ = gym.make(ID, **KW).reset(seed=7)
    v2 = cls([lambda: gym.make(ID, **KW) for _ in range(2)])
    o, _ = v2.reset(seed=7)
    assert np.array_equal(o[0], o0)
    v2.close()


@pytest.mark.parametrize("mode", ["dummy", "subproc"])
def test_sb3_vec_envs(mode):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    cls = DummyVecEnv if mode == "dummy" else SubprocVecEnv
    # "morphgym:..." imports the package in each worker (SubprocVecEnv uses forkserver)
    venv = make_vec_env("morphgym:" + ID, n_envs=2, seed=3, vec_env_cls=cls, env_kwargs=KW)
    obs = venv.reset()
    assert obs.shape == (2, 29)
    dones_seen = False
    for _ in range(12):
        obs, r, done, infos = venv.step(np.zeros((2, 5), np.float32))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(r))
        for d, inf in zip(done, infos, strict=True):
            if d:
                dones_seen = True
                assert "terminal_observation" in inf and "is_success" in inf
                assert inf["TimeLimit.truncated"]
    assert dones_seen
    venv.close()


def test_rgb_array_frames_reuse_one_figure():
    env = gym.make(ID, render_mode="rgb_array")
    env.reset(seed=0)
    f1 = env.render()
    fig = env.unwrapped._renderer.fig
    for _ in range(3):
        env.step(np.array([0.5, -0.5, 0.0, 0.0, 0.0], np.float32))
    f2 = env.render()
    assert f1.shape == (480, 640, 3) and f1.dtype == np.uint8
    assert env.unwrapped._renderer.fig is fig
    assert not np.array_equal(f1, f2)  # the wings moved
    env.close()


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gym.make(ID, render_mode="rgb_array", **KW),
        str(tmp_path / "v"),
        episode_trigger=lambda e: True,
    )
    env.reset(seed=0)
    for _ in range(10):
        _, _, te, tr, _ = env.step(np.zeros(5, np.float32))
        if te or tr:
            break
    env.close()
    videos = list((tmp_path / "v").glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000
