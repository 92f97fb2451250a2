"""``observe_heading_to_go``: one more observation entry, the reference's heading still
to turn (docs/env.md), in the single and the batched env."""

import math

import gymnasium as gym
import numpy as np
import pytest

ID = "MorphingGullWing-v1"
# 10 Hz rate actions, a short episode that still holds a whole turn of 30-60 deg
KW = dict(actuation="antisymmetric", control_hz=10.0, action_mode="rate", episode_s=20.0,
          heading_change_deg=(30.0, 60.0))  # fmt: skip


def _wrap(x):
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def test_the_entry_is_the_reference_heading_to_go_and_the_rest_unchanged():
    on, off = gym.make(ID, observe_heading_to_go=True, **KW), gym.make(ID, **KW)
    assert on.observation_space.shape == (off.observation_space.shape[0] + 1,)
    o1, i1 = on.reset(seed=4)
    o0, _ = off.reset(seed=4)
    # at the reset the whole turn is still to go: the signed heading change (rad)
    assert o1[-1] == pytest.approx(i1["heading_change"], abs=1e-6)
    assert abs(i1["heading_change"]) >= math.radians(30.0)
    np.testing.assert_array_equal(o1[:-1], o0)
    rng = np.random.default_rng(0)
    seen = [o1[-1]]
    for k in range(200):
        a = rng.uniform(-0.02, 0.02, 4).astype(np.float32)
        o1, r1, te1, tr1, info = on.step(a)
        o0, r0, te0, tr0, _ = off.step(a)
        np.testing.assert_array_equal(o1[:-1], o0, err_msg=f"step {k}")
        assert (r1, te1, tr1) == (r0, te0, tr0)
        assert o1[-1] == np.float32(_wrap(info["heading_target"] - info["psi_ref"])), k
        seen.append(o1[-1])
        if te1 or tr1:
            break
    assert info["t"] > 10.0  # past the end of the reference turn
    togo = np.abs(np.array(seen))
    # it falls monotonically to exactly zero once the reference turn is over
    assert np.all(np.diff(togo) <= 1e-7) and togo[-1] == 0.0 and togo[0] > 0.5


def test_dict_group_and_no_sensor_noise_on_it():
    env = gym.make(ID, observe_heading_to_go=True, observation="dict", **KW)
    o, _ = env.reset(seed=1)
    assert o["heading_to_go"].shape == (1,) and env.observation_space.contains(o)
    noisy = gym.make(ID, observe_heading_to_go=True, sensor_noise=0.5, **KW)
    clean = gym.make(ID, observe_heading_to_go=True, **KW)
    on, _ = noisy.reset(seed=1)
    oc, _ = clean.reset(seed=1)
    assert on[-1] == oc[-1] and not np.array_equal(on[:15], oc[:15])


def test_batched_env_observes_it_as_the_single_envs():
    N = 3
    ref = gym.make_vec(ID, num_envs=N, vectorization_mode="sync", observe_heading_to_go=True,
                       **KW)  # fmt: skip
    vec = gym.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point",
                       observe_heading_to_go=True, **KW)  # fmt: skip
    assert vec.single_observation_space == ref.single_observation_space
    o1, _ = ref.reset(seed=7)
    o2, _ = vec.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(1)
    for k in range(60):
        a = rng.uniform(-0.5, 0.5, (N, 4)).astype(np.float32)
        r1, r2 = ref.step(a), vec.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
    assert np.all(r1[0][:, -1] != 0.0)  # the turns are still under way at 6 s
    ref.close()
    vec.close()
