"""The batched vector env (morphgym.envs.vector) against N single envs, bit for bit."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from morphgym.envs.vector import MorphingGullWingVectorEnv

ID = "MorphingGullWing-v0"
# short episodes so that terminations, time limits and autoresets happen in the test
KW = dict(episode_s=0.3, heading_change_deg=(0.0, 0.0), success_hold_s=0.0, turn_start_s=0.0)


def _actions(rng, n, m, steps):
    A = rng.uniform(-1.0, 1.0, (steps, n, m))
    A[:3, 0] = 0.0  # env 0 starts with zero actions: its trim shape is held (sim.step path)
    A[5:, 1] *= 3.0  # clipped actions, violent manoeuvres on env 1
    return A


def _same(a, b, path=""):
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert a.shape == b.shape, path
        for x, y in zip(a, b, strict=True):
            _same(x, y, path)
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=path)


@pytest.mark.parametrize("diag", [False, True])
@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_batched_equals_sync_vector_env_bit_for_bit(mode, diag):
    """Observations, rewards, terminations, truncations and the whole info dict of the
    batched env equal gymnasium's SyncVectorEnv over gym.make envs (the single env's own
    sim.step, its TimeLimit) at every step, through autoresets, for either mode."""
    N, steps = 3, 40
    am = AutoresetMode.NEXT_STEP if mode == "next_step" else AutoresetMode.SAME_STEP
    ref = gym.make_vec(ID, num_envs=N, vectorization_mode="sync",
                       vector_kwargs={"autoreset_mode": am}, step_diagnostics=diag,
                       **KW)  # fmt: skip
    vec = gym.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point",
                       autoreset_mode=mode, step_diagnostics=diag, **KW)  # fmt: skip
    assert isinstance(vec.unwrapped, MorphingGullWingVectorEnv)
    assert vec.metadata["autoreset_mode"] == am
    o1, i1 = ref.reset(seed=11)
    o2, i2 = vec.reset(seed=11)
    np.testing.assert_array_equal(o1, o2)
    _same(i1, i2)
    A = _actions(np.random.default_rng(0), N, ref.single_action_space.shape[0], steps)
    n_done = n_term = 0
    for k in range(steps):
        r1 = ref.step(A[k].astype(np.float32))
        r2 = vec.step(A[k].astype(np.float32))
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
        _same(r1[4], r2[4], f"step {k} info")
        n_done += int(np.sum(r1[2] | r1[3]))
        n_term += int(np.sum(r1[2]))
    assert n_done >= N  # every env ended at least one episode (time limit 15 steps)
    ref.close()
    vec.close()


def test_reset_seeds_are_seed_plus_i_and_next_step_ignores_the_action():
    vec = MorphingGullWingVectorEnv(num_envs=2, **KW)
    single = gym.make(ID, **KW)
    obs, _ = vec.reset(seed=5)
    for i in range(2):
        np.testing.assert_array_equal(obs[i], single.reset(seed=5 + i)[0])
    a = np.zeros((2, 5))
    for _ in range(15):  # 0.3 s at 50 Hz: both truncate at step 15
        obs, rew, term, trunc, info = vec.step(a)
    assert (trunc | term).all()
    last = obs.copy()
    obs2, rew2, term2, trunc2, info2 = vec.step(np.full((2, 5), 0.9))  # the reset step
    assert not (term2 | trunc2).any() and (rew2 == 0.0).all()
    assert not np.array_equal(obs2, last)
    assert info2["t"].tolist() == [0.0, 0.0]  # the reset info


def test_sub_envs_read_their_rows_when_asked_for():
    """Between steps the batched env keeps the per-env counters in its rows; a sub-env
    reached through ``envs`` has its step count, time, state, command and episode
    record, equal to a single env stepped with the same actions (its history too)."""
    vec = MorphingGullWingVectorEnv(num_envs=2, **KW)
    single = gym.make(ID, **KW)
    vec.reset(seed=3)
    single.reset(seed=4)
    A = np.random.default_rng(2).uniform(-1.0, 1.0, (10, 2, 5)).astype(np.float32)
    for a in A:
        vec.step(a)
        single.step(a[1])
    e, s = vec.envs[1], single.unwrapped
    assert (e._k, e._t, e._in_tol, e._peak_ratio) == (s._k, s._t, s._in_tol, s._peak_ratio)
    np.testing.assert_array_equal(e._state.vector(), s._state.vector())
    np.testing.assert_array_equal(e._state.q_cmd, s._state.q_cmd)
    h1, h2 = e.history(), s.history()
    np.testing.assert_array_equal(h1.t, h2.t)
    np.testing.assert_array_equal(h1.q, h2.q)


def test_sb3_adapter_same_step_reset_and_time_limit():
    """SB3 semantics (as DummyVecEnv): on a done, the returned observation is the reset
    one, info['terminal_observation'] the last one, TimeLimit.truncated for a time-limit
    end; the trajectory equals a DummyVecEnv over gym.make envs."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from morphgym.envs.vector_sb3 import SB3VecEnv

    N = 2
    ours = SB3VecEnv(N, **KW)
    ref = DummyVecEnv([lambda: gym.make(ID, **KW) for _ in range(N)])
    ours.seed(21)
    ref.seed(21)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(1)
    seen_trunc = False
    for k in range(20):
        a = rng.uniform(-0.3, 0.3, (N, 5)).astype(np.float32)
        o1, r1, d1, inf1 = ours.step(a)
        o2, r2, d2, inf2 = ref.step(a)
        np.testing.assert_array_equal(o1, o2, err_msg=f"step {k}")
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for x, y in zip(inf1, inf2, strict=True):
            assert x.get("TimeLimit.truncated", False) == y.get("TimeLimit.truncated", False)
            if "terminal_observation" in y:
                np.testing.assert_array_equal(x["terminal_observation"],
                                              y["terminal_observation"])  # fmt: skip
                seen_trunc |= y["TimeLimit.truncated"]
            else:
                assert "terminal_observation" not in x
            np.testing.assert_array_equal(x["airspeed"], y["airspeed"])
    assert seen_trunc


def test_bad_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        MorphingGullWingVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        MorphingGullWingVectorEnv(num_envs=1, autoreset_mode="disabled")
    with pytest.raises(ValueError, match="turbulence"):
        MorphingGullWingVectorEnv(num_envs=1, turbulence="moderate")
    with pytest.raises(ValueError, match="integrator"):
        MorphingGullWingVectorEnv(num_envs=1, integrator="rkm")
    vec = MorphingGullWingVectorEnv(num_envs=2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="actions shape"):
        vec.step(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="non-finite"):
        vec.step(np.array([[0.0] * 5, [np.nan] + [0.0] * 4]))


def test_add_info_equals_gymnasiums():
    """The batched env's own ``_add_info`` builds what gymnasium's does (arrays, dtypes,
    masks), for every kind of value a step or reset info holds."""
    from gymnasium.vector.vector_env import VectorEnv

    vec = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point").unwrapped
    infos = [
        {"t": 0.5, "k": 3, "ok": True, "f32": np.float32(2.5), "v": np.arange(3.0),
         "none": None, "name": "alpha", "sub": {"a": 1.0, "b": np.ones(2)},
         "final_obs": np.zeros(4)},
        {"t": 1.5, "sub": {"a": 2.0}, "new": np.int64(7)},
        {"ok": False, "v": np.ones(3), "final_obs": np.ones(4), "name": None},
    ]  # fmt: skip
    ours, ref = {}, {}
    for i, info in enumerate(infos):
        ours = vec._add_info(ours, info, i)
        ref = VectorEnv._add_info(vec, ref, info, i)
    _same(ours, ref)

    def dtypes(d):
        return {k: dtypes(v) if isinstance(v, dict) else np.asarray(v).dtype for k, v in d.items()}

    assert dtypes(ours) == dtypes(ref)
    vec.close()


def test_read_only_and_broadcast_actions_step_the_same_compiled_kernel():
    """A read-only or broadcast actions array steps like a fresh one, through the same
    compiled step (another array type would compile the parallel kernel again)."""
    from morphgym.envs import _kernels as K

    def run(make):
        vec = gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point")
        vec.reset(seed=3)
        out = [vec.step(make(np.full((2, 5), 0.3 * s))) for s in (1, -1, 1)]
        vec.close()
        return out

    ref = run(np.array)
    n_sig = len(K.fused_steps_batch.signatures)

    def read_only(a):
        a = a.copy()
        a.setflags(write=False)
        return a

    for make in (read_only, lambda a: np.broadcast_to(a[0], a.shape)):
        got = run(make)
        for (o1, r1, te1, tr1, _), (o2, r2, te2, tr2, _) in zip(ref, got, strict=True):
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(r1, r2)
            np.testing.assert_array_equal(te1, te2)
            np.testing.assert_array_equal(tr1, tr2)
    assert len(K.fused_steps_batch.signatures) == n_sig
