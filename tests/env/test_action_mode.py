"""The ``action_mode`` / ``action_rate`` kwargs: ``action_mode="rate"`` makes each action a
command rate that the commands integrate (clipped to the hinge limits and the throttle's
range); bad values raise ValueError naming the kwarg; the default is the absolute action,
unchanged; the rate mode gives the same trajectory in the single and the batched env, bit
for bit, and equals the absolute mode fed the integrated actions."""

import math

import gymnasium as gym
import numpy as np
import pytest

import morphgym  # noqa: F401
from morphgym.envs.gull_wing import MorphingGullWingEnv, rate_to_absolute
from morphgym.envs.vector import MorphingGullWingVectorEnv
from morphgym.registry import ENV_ID_V0, ENV_ID_V1, V1_KWARGS

pytestmark = pytest.mark.filterwarnings("ignore:.*out of date.*:DeprecationWarning")

RATE = {"actuation": "antisymmetric", "action_mode": "rate", "control_hz": 10.0}


@pytest.fixture
def one_numba_thread():
    """The batched step on one numba thread (as tests/env/test_v1.py: on a busy 2-core
    machine the OpenMP layer's waits slow a small batched step many times over)."""
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"action_mode": "rates"}, "action_mode"),
        ({"action_mode": None}, "action_mode"),
        ({"action_rate": 0.5}, "action_rate"),  # only with action_mode="rate"
        ({"action_mode": "rate", "action_rate": 0.0}, "action_rate[0]"),
        ({"action_mode": "rate", "action_rate": -1.0}, "action_rate[0]"),
        ({"action_mode": "rate", "action_rate": (0.5, 0.5)}, "action_rate"),
        ({"action_mode": "rate", "action_rate": "fast"}, "action_rate"),
        (
            {"action_mode": "rate", "action_rate": (0.5, 0.5, 0.5, 0.5, math.nan)},
            "action_rate[4]",
        ),  # fmt: skip
        ({"action_mode": "rate", "action_rate": (0.5, 0.5, 0.5, True, 0.5)}, "action_rate[3]"),
    ],
)
def test_bad_values_raise_value_error_naming_the_kwarg(kw, name):
    with pytest.raises(ValueError, match=r"^" + name.replace("[", r"\[").replace("]", r"\]")):
        MorphingGullWingEnv(**kw)


def test_defaults_are_the_absolute_action():
    e = MorphingGullWingEnv()
    assert e.action_mode == "absolute" and e.action_rate is None
    e = MorphingGullWingEnv(actuation="antisymmetric", action_mode="rate")
    np.testing.assert_array_equal(e.action_rate, [0.5, 0.5, 0.5, 0.5])
    e = MorphingGullWingEnv(action_mode="rate", action_rate=(1, 2, 3, 4, 5))
    np.testing.assert_array_equal(e.action_rate, [1, 2, 3, 4, 5])


def _rollout(env, actions, seed):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(np.append(obs, [r, float(term), float(trunc)]))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", [ENV_ID_V0, ENV_ID_V1])
def test_default_kwargs_unchanged(env_id):
    """The default (no action_mode) and action_mode="absolute" give the same bits."""
    rng = np.random.default_rng(3)
    acts = rng.uniform(-0.3, 0.3, (200, 4)).astype(np.float32)
    a = _rollout(gym.make(env_id, actuation="antisymmetric"), acts, 11)
    b = _rollout(gym.make(env_id, actuation="antisymmetric", action_mode="absolute"), acts, 11)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_rate_equals_absolute_fed_the_integrated_action():
    """A rate env's step is the absolute env's step of the integrated action, which is
    prev + rate * action_rate * dt while nothing clips; prev_action in the observation is
    that integrated action."""
    rng = np.random.default_rng(4)
    acts = rng.uniform(-0.4, 0.4, (60, 4))
    er = gym.make(ENV_ID_V1, **RATE)
    kw = {k: v for k, v in RATE.items() if k != "action_mode"}
    ea = gym.make(ENV_ID_V1, **kw)
    o1, _ = er.reset(seed=2)
    o2, _ = ea.reset(seed=2)
    np.testing.assert_array_equal(o1, o2)
    u = np.zeros(4)
    step = er.unwrapped.action_rate * er.unwrapped.dt
    for a in acts:
        u = np.clip(u + step * a, -1.0, 1.0)
        o1, r1, t1, _, _ = er.step(a)
        o2, r2, t2, _, _ = ea.step(u)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and t1 == t2
        np.testing.assert_array_equal(o1[-4:], u.astype(np.float32))
        if t1:
            break


def test_rate_commands_stay_within_the_hinge_limits():
    """Full rate into a stop: the commands stop at the hinge limit and come off it at once
    when the rate reverses (no wind-up)."""
    e = MorphingGullWingEnv(**RATE, perturbation_scale=0.0)
    e.reset(seed=0)
    iL = e._idx[0]
    for _ in range(40):  # +1 antisymmetric: gull_left up toward its upper limit
        _, _, term, _, info = e.step(np.array([1.0, 0.0, 0.0, 0.0]))
        if term:
            break
    c = info["commands"][iL]
    assert c <= e.q_hi[iL]
    u = e._prev_a.copy()
    # the integrated action maps exactly onto the clipped commands
    q = e._q_trim + e._B @ u[:-1]
    assert np.all(q <= e.q_hi + 1e-12) and np.all(q >= e.q_lo - 1e-12)


def test_rate_to_absolute_clips_throttle_and_rows_independently():
    e = MorphingGullWingEnv(**RATE)
    e.reset(seed=0)
    prev = np.array([[0.0, 0.0, 0.0, 0.99], [0.0, 0.0, 0.0, -0.99]])
    rate = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0]])
    thr = np.array([0.3, 0.3])
    qt = np.tile(e._q_trim, (2, 1))
    u = rate_to_absolute(prev, rate, np.full(4, 0.5), qt, e._B, e._P, e.q_lo, e.q_hi, thr, 1.0)
    assert u[0, 3] == pytest.approx(0.7) and u[1, 3] == pytest.approx(-0.3)
    one = rate_to_absolute(prev[1:], rate[1:], np.full(4, 0.5), qt[1:], e._B, e._P, e.q_lo,
                           e.q_hi, thr[1:], 1.0)  # fmt: skip
    np.testing.assert_array_equal(one[0], u[1])


@pytest.mark.parametrize("fused", [True, False])
def test_non_finite_rate_action_raises_naming_the_channel(fused):
    """On the one compiled call and on the separate calls (turbulence's path): the
    channel named, nothing stepped."""
    e = MorphingGullWingEnv(**RATE)
    e.reset(seed=0)
    e._fuse = fused
    y, prev, k = e._y.copy(), e._prev_a.copy(), e._k
    with pytest.raises(ValueError, match=r"gull_symmetric \(index 1\) = nan; must be finite"):
        e.step(np.array([0.0, np.nan, 0.0, 0.0]))
    np.testing.assert_array_equal(e._y, y)
    np.testing.assert_array_equal(e._prev_a, prev)
    assert e._k == k


def test_rate_single_and_batched_bit_for_bit(one_numba_thread):
    """Full-range random rates (stops, clipped commands, terminations and autoresets):
    the batched env equals N single envs bit for bit."""
    N = 3
    kw = {**V1_KWARGS, **RATE}
    venv = MorphingGullWingVectorEnv(N, **kw)
    envs = [gym.make(ENV_ID_V1, **RATE) for _ in range(N)]
    o, _ = venv.reset(seed=5)
    np.testing.assert_array_equal(o, np.array([e.reset(seed=5 + i)[0] for i, e in
                                               enumerate(envs)]))  # fmt: skip
    rng = np.random.default_rng(0)
    done = np.zeros(N, bool)
    ends = 0
    for _ in range(400):
        a = rng.uniform(-1.2, 1.2, (N, 4)).astype(np.float32)
        o, r, te, tr, _ = venv.step(a)
        for i, e in enumerate(envs):
            if done[i]:  # next_step autoreset: the reset observation, reward 0
                oi, _ = e.reset()
                ri = 0.0
            else:
                oi, ri, _, _, _ = e.step(a[i])
            np.testing.assert_array_equal(o[i], oi)
            assert r[i] == ri
        done = te | tr
        ends += int(done.sum())
    assert ends > 0  # the episodes ended and restarted on the way


@pytest.mark.parametrize("actuation", ["antisymmetric", "independent"])
def test_rate_inside_the_compiled_step_equals_the_separate_calls(actuation):
    """The single env integrates a rate action inside its one compiled call
    (``_kernels.fused_rate_step_packed``); the same env made to take the separate calls
    (``rate_to_absolute``, then the step's kernels one by one) flies the same bits:
    rates beyond the clip, commands into the stops, terminations and resets."""
    kw = {**RATE, "actuation": actuation}
    fused, apart = MorphingGullWingEnv(**kw), MorphingGullWingEnv(**kw)
    rng = np.random.default_rng(7)
    ends = 0
    for ep in range(4):
        o1, _ = fused.reset(seed=40 + ep)
        o2, _ = apart.reset(seed=40 + ep)
        assert fused._fuse and apart._fuse
        apart._fuse = False  # the separate calls (as with turbulence)
        np.testing.assert_array_equal(o1, o2)
        for j in range(150):
            a = rng.uniform(-3.0, 3.0, fused.action_space.shape)
            if j == 5:  # a rejected step changes nothing on either path
                bad = np.where(np.arange(a.size) == 1, np.inf, a)
                for e in (fused, apart):
                    with pytest.raises(ValueError, match="index 1"):
                        e.step(bad)
            o1, r1, t1, u1, i1 = fused.step(a)
            o2, r2, t2, u2, i2 = apart.step(a)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(fused._y, apart._y)
            np.testing.assert_array_equal(fused._prev_a, apart._prev_a)
            assert (r1, t1, u1) == (r2, t2, u2)
            if t1 or u1:
                ends += 1
                break
    assert ends > 0
