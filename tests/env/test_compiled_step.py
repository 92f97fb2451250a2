"""The env's compiled control step (one numba call per env.step, tabulated aero)
against the same env stepped through Simulator.step and through the separate
compiled calls, the compiled reference heading, and the ``aero`` kwarg."""

import gymnasium as gym
import numpy as np
import pytest

import morphgym  # noqa: F401
from morphgym.envs._kernels import profile_at
from morphgym.envs.tasks import HeadingProfile

ID = "MorphingGullWing-v0"
KEYS = ("M1", "M2", "M3", "M4", "F1", "F2", "F3", "F4", "F_aero_b", "M_aero_b")


def _rollout(env, actions, seed):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out.append((obs, r, te, tr, info["termination"], [info[k] for k in KEYS]))
        if te or tr:
            break
    return out, env.unwrapped._y.copy()


@pytest.mark.parametrize(
    "kw",
    [{"step_diagnostics": True}, {"model": "inertia_only", "step_diagnostics": True},
     {"actuation": "antisymmetric", "step_diagnostics": True}],
)  # fmt: skip
def test_compiled_step_equals_sim_step_bit_for_bit(kw):
    """Random actions (wings moving every step), zero actions (a held shape) and
    clipped ones: observations, rewards, flags, the diagnostics and the final state
    of the compiled call equal those of sim.step on the same Simulator, bit for bit."""
    rng = np.random.default_rng(3)
    A = rng.uniform(-1.0, 1.0, (120, 5 if not kw.get("actuation") else 4)).astype(np.float32)
    A[40:60] = 0.0
    A[80:] *= 3.0
    fast = gym.make(ID, **kw)
    slow = gym.make(ID, **kw)
    assert fast.unwrapped._stepper is None  # made at the first reset
    slow.reset(seed=0)
    fast.reset(seed=0)
    assert fast.unwrapped._stepper is not None
    slow.unwrapped._stepper = None  # through sim.step
    slow.unwrapped._fuse = False
    r1, y1 = _rollout(fast, A, 5)
    r2, y2 = _rollout(slow, A, 5)
    assert len(r1) == len(r2) > 50
    np.testing.assert_array_equal(r1[0], r2[0])
    for a, b in zip(r1[1:], r2[1:], strict=True):
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:5] == b[1:5]
        for x, z in zip(a[5], b[5], strict=True):
            np.testing.assert_array_equal(x, z)
    np.testing.assert_array_equal(y1, y2)


def test_aero_exact_kwarg():
    """aero="exact" builds lattice bases at the exact shape (through sim.step) and
    stays within the table's error of the default over a random-action second."""
    rng = np.random.default_rng(1)
    A = rng.uniform(-0.5, 0.5, (50, 5)).astype(np.float32)
    ex = gym.make(ID, aero="exact")
    ex.reset(seed=2)
    assert ex.unwrapped._stepper is None
    assert ex.unwrapped.sim.fast_aero == "exact"
    tb = gym.make(ID)
    tb.reset(seed=2)
    for a in A:
        ex.step(a)
        tb.step(a)
    assert ex.unwrapped.sim.fast.n_basis_builds > 0
    ye, yt = ex.unwrapped._y, tb.unwrapped._y
    np.testing.assert_array_equal(ye[13:21], yt[13:21])  # the same actuator path
    assert np.abs(ye[7:10] - yt[7:10]).max() < 0.01  # m/s
    assert np.abs(ye[10:13] - yt[10:13]).max() < 2e-3  # rad/s
    with pytest.raises(ValueError, match="aero"):
        gym.make(ID, aero="lookup")


def _full_rollout(env, actions, fuse):
    u = env.unwrapped
    out = []
    env.reset(seed=5)
    u._fuse = u._fuse and fuse
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out.append((obs, r, te, tr, info))
        if te or tr:
            env.reset()
            u._fuse = u._fuse and fuse
    k = u._k + 1  # the last episode's record (the one History is made of)
    return out, [r[:k].copy() for r in u.record.arrays]


@pytest.mark.parametrize("kw", [{"step_diagnostics": True}, {"actuation": "antisymmetric"}])
def test_fused_step_equals_separate_calls_bit_for_bit(kw):
    """The one-call step (commands, physics, record, reference, observation, reward)
    against the same arithmetic as separate calls (command_into, the compiled physics,
    post_step_into): every return and info entry, through terminations and resets
    (the envelope stops some steps early), and the episode history."""
    na = 4 if kw.get("actuation") else 5
    A = np.random.default_rng(3).uniform(-1.3, 1.3, (700, na)).astype(np.float32)
    one, h1 = _full_rollout(gym.make(ID, **kw), A, True)
    sep, h2 = _full_rollout(gym.make(ID, **kw), A, False)
    ends = 0
    for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(one, sep, strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert (r1, te1, tr1) == (r2, te2, tr2)
        assert set(i1) == set(i2)
        for k in i1:
            np.testing.assert_array_equal(np.asarray(i1[k], dtype=object),
                                          np.asarray(i2[k], dtype=object), err_msg=k)  # fmt: skip
        ends += te1 or tr1
    assert ends >= 5
    for a, b in zip(h1, h2, strict=True):
        np.testing.assert_array_equal(a, b)


def test_compiled_profile_equals_heading_profile():
    """profile_at (in the compiled step) returns HeadingProfile.at's numbers exactly,
    trapezoidal and triangular profiles, either sign, before, during and after."""
    rng = np.random.default_rng(0)
    for change, rate, accel, start in ((1.2, 0.3, 0.2, 1.0), (-0.2, 0.5, 0.3, 0.0),
                                       (0.0, 0.3, 0.2, 0.5), (-2.0, 0.25, 0.15, 2.0)):  # fmt: skip
        p = HeadingProfile(0.7, change, rate, accel, start)
        for t in np.concatenate([rng.uniform(-1.0, 40.0, 300), [start, p.duration + start]]):
            assert profile_at(p.params, float(t)) == p.at(float(t))


def test_packed_step_model_unpacks_to_the_steppers_records():
    """pack_step_model and unpack_step_model are the two places that know the packed
    layout: unpacked, the model, the table and the basis are the TableStepper's own
    arrays, field by field and bit for bit, and the wind is the one passed in."""
    from morphgym.dynamics.control_step import pack_step_model, unpack_step_model

    env = gym.make(ID)
    env.reset(seed=0)
    stepper = env.unwrapped._stepper
    wind = np.array([1.0, -2.0, 0.5])
    model, src, scr = unpack_step_model(*pack_step_model(stepper), wind)

    def same(a, b, where):
        if isinstance(b, tuple):
            assert isinstance(a, tuple) and len(a) == len(b), where
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                same(x, y, f"{where}[{i}]")
        else:
            x, y = np.asarray(a), np.asarray(b)
            assert x.shape == y.shape and np.array_equal(x, y), where

    act, thrust, mass, envr, limits = stepper.fp.model
    same(tuple(model.act), tuple(act), "act")
    same(tuple(model.thrust), tuple(thrust), "thrust")
    same(tuple(model.mass), tuple(mass), "mass")
    same(tuple(model.limits), tuple(limits), "limits")
    same((model.env[0], *model.env[2:]), (envr[0], *envr[2:]), "env")
    assert np.array_equal(model.env.wind_e, wind)
    same(tuple(src.table), tuple(stepper.tab), "table")
    same(tuple(src.basis)[:5], tuple(stepper.aero)[:5], "basis")
    assert bool(src.basis.on) == bool(stepper.aero[5]) and src.rho == stepper.rho
    env.close()
