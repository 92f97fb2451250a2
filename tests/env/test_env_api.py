"""MorphingGullWing against Gymnasium's and SB3's conventions (docs/env.md): the current
version, v1 (making v0 now warns, as gymnasium does for an outdated version)."""

import math
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import morphgym
from morphgym.envs import MorphingGullWingEnv
from morphgym.envs.tasks import REWARD_TERMS, HeadingProfile, reward_terms


def make(**kw):
    return gym.make("MorphingGullWing-v1", **kw)


def test_registered_with_limits():
    spec = gym.spec("MorphingGullWing-v0")
    assert spec.max_episode_steps == 1500
    assert spec.reward_threshold is not None
    assert spec.entry_point == "morphgym.envs.gull_wing:MorphingGullWingEnv"


def test_v1_time_limit_is_the_envs_own():
    # v0's registered TimeLimit (1500 steps) cut a 35 s episode at 50 Hz at 30 s; from
    # v1 the episode ends at episode_s, in the single and the batched env alike
    assert gym.spec("MorphingGullWing-v1").max_episode_steps is None
    env = make(task="hold", episode_s=31.0, control_hz=50.0)
    assert not any(isinstance(w, gym.wrappers.TimeLimit) for w in _wrappers(env))
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, env.action_space.dtype)
    k, term, trunc = 0, False, False
    while not (term or trunc) and k < 2000:
        _, _, term, trunc, info = env.step(a)
        k += 1
    assert (k, trunc, term) == (1550, True, False) and info["t"] == pytest.approx(31.0)
    venv = gym.make_vec("MorphingGullWing-v1", num_envs=2, vectorization_mode="vector_entry_point",
                        episode_s=35.0)  # fmt: skip
    assert venv.max_episode_steps == 1750
    venv.close()
    env.close()


def _wrappers(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


def test_module_path_id_registers_without_import():
    code = (
        "import gymnasium as gym, sys\n"
        "assert 'morphgym' not in sys.modules\n"
        "env = gym.make('morphgym:MorphingGullWing-v0')\n"
        "print(type(env.unwrapped).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "MorphingGullWingEnv" in out.stdout


def test_physics_core_imports_no_gymnasium():
    # morphgym/__init__ registers the env (lazily: the env module is imported by gym.make);
    # the physics modules themselves never import gymnasium
    root = morphgym.__path__[0]
    for mod in ("sim", "dynamics/eom", "dynamics/fast", "aero/vlm", "analysis/trim"):
        with open(f"{root}/{mod}.py") as fh:
            src = fh.read()
        assert "import gymnasium" not in src and "from gymnasium" not in src, mod
    assert "morphgym.envs.gull_wing" in gym.spec("MorphingGullWing-v0").entry_point


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"observation": "dict", "actuation": "antisymmetric"},
        {"task": "hold"},
        {"observe_heading_to_go": True},
    ],
    ids=["default", "dict-antisymmetric", "hold", "heading-to-go"],
)
def test_gymnasium_and_sb3_check_env_without_warnings(kw):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(make(**kw).unwrapped)
        sb3_check_env(make(**kw).unwrapped)


def test_spaces_and_observation_dtype():
    env = make()
    assert env.action_space == gym.spaces.Box(-1, 1, (5,), np.float32)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (29,)
    assert env.observation_space.contains(obs)
    env2 = make(actuation="antisymmetric", observation="dict")
    assert env2.action_space.shape == (4,)
    o2, _ = env2.reset(seed=3)
    assert set(o2) == {"flight", "rates", "attitude", "tracking", "morph", "thrust", "prev_action"}
    assert env2.observation_space.contains(o2)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("actuation", ["independent", "antisymmetric"])
def test_non_finite_action_names_the_channel(bad, actuation):
    env = make(actuation=actuation)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, np.float32)
    a[2] = bad
    name = env.unwrapped.action_names[2]
    with pytest.raises(ValueError, match=name):
        env.step(a)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(7, np.float32))


def test_out_of_range_actions_are_clipped():
    e1, e2 = make(), make()
    e1.reset(seed=5)
    e2.reset(seed=5)
    o1, r1, *_ = e1.step(np.array([3.0, -7.0, 2.0, -2.0, 9.0], np.float32))
    o2, r2, *_ = e2.step(np.array([1.0, -1.0, 1.0, -1.0, 1.0], np.float32))
    assert np.array_equal(o1, o2) and r1 == r2


def test_commands_follow_the_documented_scaling():
    env = make()
    env.reset(seed=0)
    u = env.unwrapped
    a = np.array([0.1, -0.2, 0.3, -0.4, 0.5], np.float32)
    *_, info = env.step(a)
    q0, thr0 = u._q_trim, u._thr_trim
    assert np.any(q0 != 0)
    names = u.ac.morph_names
    cmd = info["commands"]
    a64 = a.astype(float)
    scale = {"gull_left": 1.0, "gull_right": 1.0, "ruddervon_left": 0.4, "ruddervon_right": 0.4}
    for j, name in enumerate(scale):
        i = names.index(name)
        want = np.clip(q0[i] + scale[name] * a64[j], u.q_lo[i], u.q_hi[i])
        assert cmd[i] == pytest.approx(want, abs=1e-12), name
    assert cmd[-1] == pytest.approx(np.clip(thr0 + a64[4], 0.0, 1.0), abs=1e-12)


def test_antisymmetric_positive_is_the_right_turn_sense():
    """Positive antisymmetric action: right wing toward the inverted gull (negative),
    left toward the seagull (positive), about the symmetric trim."""
    env = make(actuation="antisymmetric")
    env.reset(seed=0)
    u = env.unwrapped
    names = u.ac.morph_names
    a = float(np.float32(0.05))
    *_, info = env.step(np.array([a, 0.0, 0.0, 0.0], np.float32))
    iL, iR = names.index("gull_left"), names.index("gull_right")
    gl, gr = info["commands"][iL], info["commands"][iR]
    g0 = u._q_trim[iL]
    # the commands stay clipped to the hinge limits (vehicle data, not pinned here)
    assert gr == pytest.approx(np.clip(g0 - a, u.q_lo[iR], u.q_hi[iR]), abs=1e-12)
    assert gl == pytest.approx(np.clip(g0 + a, u.q_lo[iL], u.q_hi[iL]), abs=1e-12)
    assert gr < g0 and gl >= g0


@pytest.mark.parametrize("shape", ["quadratic", "asymptotic"])
def test_reward_terms_sum_to_reward_exactly(shape):
    env = make(reward_weights={"morph_energy": 0.05, "termination": 5.0, "roll_rate": 0.1,
                               "pitch_rate": 0.1}, reward_shape=shape)  # fmt: skip
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    seen = 0
    prev = np.zeros(5)

    def da_sq(u):
        return float(np.mean((u._prev_a - prev) ** 2))

    for _ in range(150):
        _, r, te, tr, info = env.step(rng.uniform(-0.7, 0.7, 5).astype(np.float32) * 1.5)
        terms = info["reward_terms"]
        assert tuple(terms) == REWARD_TERMS
        s = 0.0
        for k in REWARD_TERMS:
            s += terms[k]
        assert r == s
        assert r == sum(terms.values())
        # the compiled terms against the reference formulas of morphgym.envs.tasks
        u = env.unwrapped
        psq = float(np.mean(u._state.p**2))
        ref = reward_terms(u.weights, info["heading_error"], info["altitude_error"],
                           info["airspeed_error"], info["beta"], da_sq(u), psq, te,
                           u._state.omega_b[0], u._state.omega_b[1], shape)  # fmt: skip
        for k in REWARD_TERMS:
            assert terms[k] == pytest.approx(ref[k], rel=1e-9, abs=1e-12), k
        seen += terms["control_rate"] != 0.0 and terms["roll_rate"] != 0.0
        prev = env.unwrapped._prev_a.copy()
        if te or tr:
            env.reset()
            prev = np.zeros(5)
    assert seen > 0


def test_step_info_carries_the_evaluation_quantities():
    env = make(step_diagnostics=True)
    env.reset(seed=2)
    *_, info = env.step(np.full(5, 0.3, np.float32))
    for k in ("psi_ref", "heading_error", "altitude_error", "airspeed_error", "alpha", "beta",
              "airspeed", "morph_velocity_ratio", "peak_morph_velocity_ratio"):  # fmt: skip
        assert np.isfinite(info[k]), k
    for k in ("M1", "M2", "M3", "M4", "F1", "F2", "F3", "F4", "F_aero_b", "M_aero_b"):
        assert np.asarray(info[k]).shape == (3,) and np.all(np.isfinite(info[k])), k
    # the wings move: the morphing moment M4 is not zero and the validity ratio is positive
    assert np.linalg.norm(info["M4"]) > 0 and info["morph_velocity_ratio"] > 0
    assert info["termination"] is None


def test_history_is_a_plottable_history(tmp_path):
    env = make()
    env.reset(seed=4)
    for _ in range(25):
        env.step(np.array([0.2, -0.2, 0.0, 0.0, 0.0], np.float32))
    hist = env.unwrapped.history()
    assert isinstance(hist, morphgym.History)
    assert hist.t.shape == (26,) and hist.M4.shape == (26, 3)
    assert np.allclose(np.diff(hist.t), 0.02)
    fig = hist.plot(tmp_path / "h.png")
    assert (tmp_path / "h.png").stat().st_size > 1000
    del fig


def test_reset_options_fix_the_draws():
    env = make()
    _, info = env.reset(seed=0, options={"heading_change_deg": -45.0})
    assert info["heading_change"] == pytest.approx(math.radians(-45.0))
    assert info["heading_target"] == pytest.approx(info["psi_ref"] - math.radians(45.0))
    st = morphgym.State.flight(env.unwrapped.ac, 90.0, euler_deg=(0, 0, 30), R_e=(0, 0, -200))
    st.q_cmd[:] = env.unwrapped._q_trim
    st.q[:] = env.unwrapped._q_trim
    o, info = env.reset(seed=0, options={"initial_state": st})
    assert info["altitude_ref"] == 200.0
    assert info["psi_ref"] == pytest.approx(math.radians(30.0))
    with pytest.raises(ValueError, match="turbulence_seed"):
        env.reset(options={"turbulence_seed": -1})
    with pytest.raises(ValueError, match="unknown"):
        env.reset(options={"wind": 3})
    e = make(task="hold")
    _, i1 = e.reset(seed=0, options={"turbulence_seed": 7})
    _, i2 = e.reset(seed=1, options={"turbulence_seed": 7})
    assert i1["turbulence_seed"] == i2["turbulence_seed"] == 7


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"model": "stiff"}, "model"),
        ({"actuation": "roll"}, "actuation"),
        ({"task": "loop"}, "task"),
        ({"mesh": "tiny"}, "mesh"),
        ({"integrator": "euler"}, "integrator"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 1.5}, "substeps"),
        ({"substeps": "2"}, "substeps"),
        ({"control_hz": -5}, "control_hz"),
        ({"episode_s": 0}, "episode_s"),
        ({"heading_change_deg": (90, 30)}, "heading_change_deg"),
        ({"heading_change_deg": (30, 179)}, "heading_change_deg"),
        ({"turn_rate_deg_s": 0}, "turn_rate_deg_s"),
        ({"airspeed_range": (5, 90)}, "airspeed_range"),
        ({"altitude_range": (200, "a")}, "altitude_range"),
        ({"actuator_omega": -1}, "actuator_omega"),
        ({"actuator_omega_range": (0, 10)}, "actuator_omega_range"),
        ({"mass_scale_range": (0.1, 1.0)}, "mass_scale_range"),
        ({"inertia_scale_range": (1.0, 3.0)}, "inertia_scale_range"),
        ({"wind_e": (1, 2)}, "wind_e"),
        ({"turbulence": "hurricane"}, "turbulence"),
        ({"sensor_noise": -0.1}, "sensor_noise"),
        ({"reward_weights": {"speed": 1.0}}, "reward_weights"),
        ({"reward_weights": {"heading": -1.0}}, "reward_weights"),
        ({"observation": "image"}, "observation"),
        ({"step_diagnostics": 1}, "step_diagnostics"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"max_roll_deg": 0}, "max_roll_deg"),
        ({"aircraft": 3}, "aircraft"),
        ({"perturbation_scale": math.nan}, "perturbation_scale"),
    ],
)
def test_invalid_kwargs_name_themselves(kw, name):
    with pytest.raises(ValueError, match=name):
        MorphingGullWingEnv(**kw)


def test_pickle_round_trip_continues_bit_for_bit():
    env = MorphingGullWingEnv()
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(10):
        env.step(rng.uniform(-0.3, 0.3, 5).astype(np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        a = rng.uniform(-0.3, 0.3, 5).astype(np.float32)
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        assert np.array_equal(o1, o2) and r1 == r2
    # a registered env survives the round trip through gym.make's wrappers too
    w = pickle.loads(pickle.dumps(make()))
    w.reset(seed=0)


def test_heading_profile_is_rate_and_acceleration_limited():
    p = HeadingProfile(0.3, math.radians(-100), math.radians(6), math.radians(3), 1.0)
    t = np.arange(0, 30, 0.01)
    psi = np.array([p.at(x)[0] for x in t])
    r = np.array([p.at(x)[1] for x in t])
    assert psi[0] == 0.3 and psi[-1] == pytest.approx(p.target, abs=1e-12)
    assert np.max(np.abs(r)) <= math.radians(6) + 1e-12
    # the rate is the derivative of the heading and changes at most at accel
    assert np.allclose(np.gradient(psi, t)[5:-5], r[5:-5], atol=2e-3)
    assert np.max(np.abs(np.diff(r))) <= math.radians(3) * 0.01 + 1e-12
    assert p.duration == pytest.approx(HeadingProfile.duration_of(p.change, p.r, p.a))


def test_episode_end_sets_is_success_and_time_limit_truncates():
    env = make(episode_s=1.0, max_episode_steps=50, task="hold", turbulence="none",
               success_hold_s=0.5)  # fmt: skip
    env.reset(seed=0)
    n = 0
    while True:
        _, _, te, tr, info = env.step(np.zeros(5, np.float32))
        n += 1
        if te or tr:
            break
        assert "is_success" not in info
    assert n == 50 and tr and not te
    assert info["is_success"] is True


def test_adaptive_integrator_and_substeps_run_the_same_task():
    """integrator="rkm" (the exact path) and RK4 with the default (1), 2 or 4 substeps
    agree closely over half a second of moving wings (the compiled path's
    approximation plus RK4 error)."""
    a = np.array([0.3, -0.3, 0.1, 0.1, 0.0], np.float32)
    res = {}
    for kw in ({"integrator": "rkm"}, {}, {"substeps": 2}, {"substeps": 4}):
        env = make(step_diagnostics=False, perturbation_scale=0.0, **kw)
        env.reset(seed=0)
        for _ in range(25):
            *_, info = env.step(a)
        res[tuple(kw.items())] = info
    ref = res[(("integrator", "rkm"),)]
    for key, info in res.items():
        assert info["roll"] == pytest.approx(ref["roll"], abs=math.radians(0.2)), key
        assert info["airspeed"] == pytest.approx(ref["airspeed"], abs=0.05), key
    assert abs(ref["roll"]) > math.radians(0.5)  # the manoeuvre did roll the aircraft


def test_step_loads_agree_with_the_exact_lattice():
    """info's M4 and aero loads come from the step's own aero model; against the exact
    lattice at the same states they agree to 1% of each vector's size."""
    env = make(step_diagnostics=True)
    env.reset(seed=0)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    for _ in range(30):
        *_, te, tr, info = env.step(rng.uniform(-0.5, 0.5, 5).astype(np.float32))
        y = u._state.vector()
        cmd = info["commands"]
        exact = u.sim.eom.evaluate(0.0, y, cmd[:-1], cmd[-1], diagnostics=True)[1]
        for k in ("M4", "F_aero_b", "M_aero_b"):
            scale = max(np.abs(exact[k]).max(), 1e-6)
            assert np.abs(info[k] - exact[k]).max() <= 0.01 * scale, k
        if te or tr:
            break


@pytest.mark.parametrize(("hz", "n"), [(50.0, 1), (100.0, 1), (30.0, 2), (10.0, 5)])
def test_default_substeps_are_the_fewest_rk4_steps_of_at_most_20_ms(hz, n):
    assert make(control_hz=hz).unwrapped.substeps == n
    assert make(control_hz=hz, substeps=3).unwrapped.substeps == 3
