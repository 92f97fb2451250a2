"""MorphingGullWing-v1 (morphgym.registry): its registered kwargs; v0 unchanged (the
class's defaults, bit for bit, with v0's tracking-only success); v1's is_success and
info["success_checks"] equal morphgym.envs.quality on the env's own episode record,
single and batched; its new kwargs validated."""

import math
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest

import morphgym  # noqa: F401
from morphgym.envs import quality
from morphgym.envs.gull_wing import MorphingGullWingEnv
from morphgym.registry import ENV_ID_V0, ENV_ID_V1, V1_KWARGS

pytestmark = pytest.mark.filterwarnings("ignore:.*out of date.*:DeprecationWarning")


def _same(a, b, path=""):
    """Equal bit for bit (dicts and arrays recursively, NaN equal to NaN)."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, np.ndarray | float | int | np.floating | np.integer) and not isinstance(
        a, bool
    ):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=path)
    else:
        assert a == b, path


def _gulls(u):
    names = list(u.ac.morph_names)
    return names.index("gull_left"), names.index("gull_right")


def _quality(u, terminated):
    return quality.episode_quality(u.episode_record(), float(u.dt), _gulls(u), u.criterion,
                                   terminated)  # fmt: skip


# ------------------------------------------------------------------ registration
def test_registered_kwargs():
    assert gym.spec(ENV_ID_V1).kwargs == V1_KWARGS
    assert gym.spec(ENV_ID_V0).kwargs == {}
    env = gym.make(ENV_ID_V1)
    for k, v in V1_KWARGS.items():
        assert env.spec.kwargs[k] == v, k
    u = env.unwrapped
    assert u.criterion == quality.SuccessCriterion(
        heading_tol=math.radians(5.0), altitude_tol=30.0, hold_s=5.0,
        roll_p2p=math.radians(5.0), cmd_rate=math.radians(20.0), no_stop_contact=True,
    )  # fmt: skip
    limits = {v.name: v.rate_limit for v in u.ac.morph_vars}
    assert limits["gull_left"] == limits["gull_right"] == pytest.approx(math.radians(40.0))
    assert limits["ruddervon_left"] == pytest.approx(math.radians(70.0))
    assert limits["ruddervon_right"] == pytest.approx(math.radians(70.0))
    assert gym.make(ENV_ID_V0).spec.kwargs == {}
    v0 = gym.make(ENV_ID_V0).unwrapped
    assert not v0.criterion.strict and v0.actuator_rate_limit is None
    # a user's kwargs override the version's
    u = gym.make(ENV_ID_V1, success_roll_p2p_deg=8.0, actuator_rate_limit_deg_s=None).unwrapped
    assert u.criterion.roll_p2p == pytest.approx(math.radians(8.0))
    assert u.criterion.cmd_rate == pytest.approx(math.radians(20.0))
    assert u.actuator_rate_limit is None


# ------------------------------------------------------------------ v0 unchanged
def _episode(env, seed, scale, kwargs_reset=None):
    """A seeded episode of uniform random actions times ``scale``: the per-step returns."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed, options=kwargs_reset)
    out = [(obs, info)]
    done = False
    while not done:
        a = (scale * rng.uniform(-1.0, 1.0, env.action_space.shape)).astype(np.float32)
        step = env.step(a)
        out.append(step)
        done = step[2] or step[3]
    return out


def _v0_tracking_rule(steps, u):
    """v0's is_success from the step infos alone: not terminated, and the heading within
    5 deg of the target and the altitude within 30 m at each step of the last 5 s."""
    *_, (_, _, term, _, _) = steps
    m = int(round(u.success_hold_s / u.dt))
    infos = [s[4] for s in steps[1:]]
    last = infos[-m:]
    return bool(
        not term
        and len(infos) >= m
        and all(abs(i["heading_error_target"]) <= u.success_heading_tol for i in last)
        and all(abs(i["altitude_error"]) <= u.success_altitude_tol for i in last)
    )


@pytest.mark.parametrize("seed, scale", [(0, 1.0), (1, 0.05)])
def test_v0_equals_the_class_defaults_bit_for_bit(seed, scale):
    a = _episode(gym.make(ENV_ID_V0), seed, scale)
    raw = MorphingGullWingEnv()
    b = _episode(raw, seed, scale)
    assert len(a) == len(b)
    _same(a[0][0], b[0][0], "reset obs")
    _same(a[0][1], b[0][1], "reset info")
    for k, (x, y) in enumerate(zip(a[1:], b[1:], strict=True)):
        for i in range(4):
            _same(x[i], y[i], f"step {k} [{i}]")
        _same(x[4], y[4], f"step {k} info")
    last = a[-1][4]
    assert "success_checks" not in last
    assert last["is_success"] == _v0_tracking_rule(a, raw)
    assert last["is_success"] is False  # random actions: terminated, or no turn flown


@pytest.mark.parametrize("seed", [0, 1])
def test_v0_success_is_the_tracking_rule(seed):
    """A hold flown with small random actions: tracked to the end, so v0 succeeds whatever
    the roll, stops or command rate; v0's is_success is the tracking rule."""
    env = gym.make(ENV_ID_V0, task="hold", turbulence=None)
    steps = _episode(env, seed, 0.01)
    last = steps[-1][4]
    assert "success_checks" not in last
    assert last["is_success"] is True
    assert last["is_success"] == _v0_tracking_rule(steps, env.unwrapped)
    # the same episode as the quality module's tracking (v0's criterion is not strict)
    e = _quality(env.unwrapped, steps[-1][2])
    assert e["tracking_hold"] is True


# ------------------------------------------------------------------ v1's criterion
def _lqr(env):
    from agents.controllers import make_controller

    return make_controller("lqr", env)


def _act(mode, ctrl, obs, info, k, rng, m):
    """The episode's actions: the lqr controller; the lqr with a square-wave symmetric
    gull dither (tracks, but a command rate RMS near 57 deg/s); random full actions
    (terminated); the lqr with a full antisymmetric step for the last 6 s (stop contact,
    roll, tracking lost)."""
    if mode == "random":
        return rng.uniform(-1.0, 1.0, m).astype(np.float32)
    a = np.array(ctrl(obs, info), np.float32)
    if mode == "dither":
        a[1] += 0.05 if (k // 25) % 2 == 0 else -0.05
    elif mode == "stop" and k >= 1200:
        a[:] = [1.0, 0.0, 0.0, 0.0]
    return a


MODES = ("lqr", "dither", "random", "stop")


def test_v1_is_success_agrees_with_episode_quality():
    # the commands may reach the stops here (command_margin_deg=0), so that the "stop"
    # episode has its stop contact; the criterion is v1's
    env = gym.make(ENV_ID_V1, actuation="antisymmetric", command_margin_deg=0.0)
    u = env.unwrapped
    ctrl = _lqr(env)
    got = {}
    for seed, mode in enumerate(MODES):
        rng = np.random.default_rng(seed)
        obs, info = env.reset(seed=seed)
        ctrl.reset(obs, info)
        k, done = 0, False
        while not done:
            a = _act(mode, ctrl, obs, info, k, rng, 4)
            obs, _, term, trunc, info = env.step(a)
            k += 1
            done = term or trunc
        checks = info["success_checks"]
        assert set(checks) == {"roll_p2p", "pitch_p2p", "stop_contact", "cmd_rate_rms",
                               "tracking"}  # fmt: skip
        e = _quality(u, term)
        assert info["is_success"] == e["strict_success"], mode
        assert checks["tracking"] == e["tracking_hold"], mode
        assert math.degrees(checks["roll_p2p"]) == pytest.approx(e["roll_p2p_deg"], rel=1e-12)
        assert math.degrees(checks["cmd_rate_rms"]) == pytest.approx(
            e["cmd_rate_rms_deg_s"], rel=1e-12
        )
        assert checks["stop_contact"] == e["stop_contact_hold"]
        # the evaluation's own figures are the same on a v1 env (its criterion is v1's)
        from agents.metrics import flight_quality, protocol_criterion

        assert protocol_criterion(env) is u.criterion
        assert flight_quality(env, term)["strict_success"] == e["strict_success"]
        got[mode] = (info["is_success"], checks, term)
    # each episode is the case it was built to be
    assert got["lqr"][0] is True
    ok, c, term = got["dither"]
    assert not ok and c["tracking"] and not term and c["cmd_rate_rms"] > math.radians(20.0)
    ok, c, term = got["random"]
    assert not ok and term
    ok, c, term = got["stop"]
    assert not ok and c["stop_contact"] and not term


@pytest.fixture
def one_numba_thread():
    """The batched step on one numba thread: on a busy 2-core machine the OpenMP layer's
    waits made a 4-row step some 25 times slower (measured 12 ms against 0.5 ms)."""
    import numba

    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def test_v1_batched_is_success_agrees_with_episode_quality_and_single_envs(one_numba_thread):
    """Each row's last info (gymnasium's vector format) against episode_quality on the
    row's own record, and against a single env flown with the same seed and actions."""
    N = len(MODES)
    vec = gym.make_vec(ENV_ID_V1, num_envs=N, vectorization_mode="vector_entry_point",
                       actuation="antisymmetric")  # fmt: skip
    sub = vec.unwrapped.envs
    assert sub[0].criterion.strict and sub[0].actuator_rate_limit is not None
    ctrls = [_lqr(e) for e in sub]
    rngs = [np.random.default_rng(i) for i in range(N)]
    obs, _ = vec.reset(seed=10)
    for i in range(N):  # the controller reads the reset's info (trim), then obs only
        ctrls[i].reset(obs[i], vec.unwrapped.env_infos[i])
    actions = [[] for _ in range(N)]
    result = [None] * N
    k = 0
    while any(r is None for r in result):
        A = np.zeros((N, 4), np.float32)
        for i in range(N):
            if result[i] is None:
                A[i] = _act(MODES[i], ctrls[i], obs[i], None, k, rngs[i], 4)
                actions[i].append(A[i].copy())
        obs, _, term, trunc, vinfo = vec.step(A)
        k += 1
        for i in np.flatnonzero(term | trunc):
            if result[i] is not None:
                continue
            assert vinfo["_is_success"][i] and vinfo["_success_checks"][i]
            sc = vinfo["success_checks"]
            checks = {key: sc[key][i].item() for key in ("roll_p2p", "pitch_p2p",
                                                         "stop_contact", "cmd_rate_rms",
                                                         "tracking")}  # fmt: skip
            u = vec.unwrapped.envs[i]  # its record: the ended episode until the next step
            e = _quality(u, bool(term[i]))
            assert bool(vinfo["is_success"][i]) == e["strict_success"], MODES[i]
            assert checks["tracking"] == e["tracking_hold"]
            assert checks["stop_contact"] == e["stop_contact_hold"]
            assert math.degrees(checks["roll_p2p"]) == pytest.approx(e["roll_p2p_deg"], rel=1e-12)
            result[i] = (bool(vinfo["is_success"][i]), checks, bool(term[i]))
    vec.close()
    assert [r[0] for r in result] == [True, False, False, False]
    # the same seeds and actions on single envs: the same success and checks
    env = gym.make(ENV_ID_V1, actuation="antisymmetric")
    for i in range(N):
        env.reset(seed=10 + i)
        for a in actions[i]:
            _, _, term, trunc, info = env.step(a)
        assert term or trunc
        assert info["is_success"] == result[i][0]
        _same(info["success_checks"], result[i][1], MODES[i])


# ------------------------------------------------------------------ bad kwargs
@pytest.mark.parametrize(
    "kw",
    [
        {"success_roll_p2p_deg": -1},
        {"success_pitch_p2p_deg": 0.0},
        {"success_pitch_p2p_deg": "2"},
        {"success_roll_p2p_deg": 0.0},
        {"success_roll_p2p_deg": math.nan},
        {"success_roll_p2p_deg": "5"},
        {"success_cmd_rate_deg_s": 0},
        {"success_cmd_rate_deg_s": math.inf},
        {"actuator_rate_limit_deg_s": (0, 10)},
        {"actuator_rate_limit_deg_s": (40, -1)},
        {"actuator_rate_limit_deg_s": (40, 2e4)},
        {"actuator_rate_limit_deg_s": (1,)},
        {"actuator_rate_limit_deg_s": (40, 70, 70)},
        {"actuator_rate_limit_deg_s": 40.0},
        {"actuator_rate_limit_deg_s": "fast"},
        {"actuator_rate_limit_deg_s": (40, math.nan)},
        {"success_no_stop_contact": "yes"},
        {"success_no_stop_contact": 1},
    ],
    ids=lambda kw: f"{next(iter(kw))}={next(iter(kw.values()))!r}",
)
def test_bad_kwargs_raise_value_error_naming_them(kw):
    (name,) = kw
    with pytest.raises(ValueError, match=re.escape(name)):
        gym.make(ENV_ID_V1, **kw)
    with pytest.raises(ValueError, match=re.escape(name)):
        MorphingGullWingEnv(**kw)


def test_good_new_kwargs_on_v0():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = gym.make(ENV_ID_V0, actuator_rate_limit_deg_s=[30, 1e4], success_cmd_rate_deg_s=1e5,
                     success_no_stop_contact=True).unwrapped  # fmt: skip
    limits = {v.name: v.rate_limit for v in u.ac.morph_vars}
    assert limits["gull_left"] == pytest.approx(math.radians(30.0))
    assert limits["ruddervon_right"] == pytest.approx(math.radians(1e4))
    assert u.criterion.strict and u.criterion.roll_p2p is None
