"""The env on the physics core: wind fed per step, determinism, the trim hold, the stress run."""

import time
import zlib

import gymnasium as gym
import numpy as np
import pytest

import morphgym


def make(**kw):
    return gym.make("MorphingGullWing-v0", **kw)


def test_set_wind_equals_a_simulator_built_with_that_wind():
    ac = morphgym.load_aircraft("gull_wing")
    tr = morphgym.trim(ac, 90.0, mesh="coarse")
    w = np.array([3.0, -2.0, 1.5])
    cmd = np.concatenate((tr.state.q_cmd + np.array([0.05, -0.05, 0.02, 0.0]), [0.3]))
    ref = morphgym.Simulator(ac, mesh="coarse", integrator="rk4", dt=0.01, wind_e=tuple(w))
    sim = morphgym.Simulator(ac, mesh="coarse", integrator="rk4", dt=0.01)
    sim.set_wind(w)
    s_ref, s = tr.state, tr.state
    for _ in range(5):
        s_ref = ref.step(s_ref, cmd, 0.02)
        s = sim.step(s, cmd, 0.02)
    assert np.array_equal(s.vector(), s_ref.vector())
    # and it is not a no-op
    s0 = morphgym.Simulator(ac, mesh="coarse", integrator="rk4", dt=0.01).step(tr.state, cmd, 0.02)
    assert not np.array_equal(s0.vector(), sim.step(tr.state, cmd, 0.02).vector())


def _rollout(env, n, seed):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    resets = 0
    for k in range(n):
        # a mix of smooth and jumpy actions so that shapes move and hold
        a = rng.uniform(-0.4, 0.4, env.action_space.shape) if k % 7 else np.zeros(5)
        obs, r, te, tr, _ = env.step(a.astype(np.float32))
        out.append(obs)
        rewards.append(r)
        if te or tr:
            obs, _ = env.reset()
            out.append(obs)
            resets += 1
    return np.array(out), np.array(rewards), resets


def test_same_seed_gives_bit_identical_rollouts_across_resets():
    kw = {"episode_s": 4.0, "max_episode_steps": 200, "task": "hold", "success_hold_s": 2.0}
    o1, r1, n1 = _rollout(make(**kw), 1000, 123)
    o2, r2, n2 = _rollout(make(**kw), 1000, 123)
    assert n1 >= 4  # the rollout crossed several resets
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _, _ = _rollout(make(**kw), 50, 124)
    assert not np.array_equal(o1[:10], o3[:10])


def test_trim_hold_stays_in_the_envelope_for_30_s_in_still_air():
    env = make(task="hold", turbulence="none", perturbation_scale=0.0)
    env.reset(seed=0)
    n = 0
    while True:
        _, _, te, tr, info = env.step(np.zeros(5, np.float32))  # zero action = trim commands
        n += 1
        assert not te, info.get("termination_detail")
        if tr:
            break
    assert n == 1500 and info["t"] == pytest.approx(30.0)
    assert info["is_success"] is True
    assert abs(info["altitude_error"]) < 1.0 and abs(info["airspeed_error"]) < 0.5


def _extreme(kind, k, rng, n):
    if kind == "random":
        return rng.uniform(-1, 1, n)
    if kind == "plus":
        return np.ones(n)
    if kind == "minus":
        return -np.ones(n)
    if kind == "alternating":
        return np.ones(n) * (1 if k % 2 else -1)
    # bang-bang: channel i at +-1, switched every 5 (i + 1) steps
    return np.where((k // (5 + np.arange(n) * 5)) % 2, 1.0, -1.0)


@pytest.mark.parametrize("model", ["full", "inertia_only", "rigid"])
@pytest.mark.parametrize("actuation", ["independent", "antisymmetric"])
def test_stress_random_and_extreme_actions_stay_finite(model, actuation):
    """20,000 steps over the six (model, actuation) cases: 3,334 each, kinds in turn."""
    env = make(model=model, actuation=actuation, step_diagnostics=False,
               max_episode_steps=400, episode_s=8.0, success_hold_s=1.0,
               heading_change_deg=(10.0, 20.0))  # fmt: skip
    rng = np.random.default_rng(zlib.crc32(f"{model}{actuation}".encode()))
    n = env.action_space.shape[0]
    kinds = ["random", "plus", "minus", "alternating", "bangbang"]
    env.reset(seed=1)
    reasons = {}
    kind_i, k_ep = 0, 0
    t0 = time.perf_counter()
    for step in range(3334):
        a = _extreme(kinds[kind_i], k_ep, rng, n).astype(np.float32)
        obs, r, te, tr, info = env.step(a)
        k_ep += 1
        assert np.all(np.isfinite(obs)) and np.isfinite(r), (step, kinds[kind_i])
        assert env.observation_space.contains(obs)
        if te:
            assert info["termination"] and info["termination_detail"], info
            reasons[info["termination"]] = reasons.get(info["termination"], 0) + 1
        if te or tr:
            assert "is_success" in info
            env.reset()
            kind_i = (kind_i + 1) % len(kinds)
            k_ep = 0
    print(f"\n{model}/{actuation}: {time.perf_counter() - t0:.1f} s, terminations {reasons}")
    assert reasons  # extreme actions do leave the envelope, and say why


def test_randomised_mass_and_actuator_change_the_dynamics_reproducibly():
    kw = {"mass_scale_range": (0.8, 1.2), "inertia_scale_range": (0.9, 1.1),
          "actuator_omega_range": (8.0, 30.0)}  # fmt: skip
    e1, e2, e0 = make(**kw), make(**kw), make()
    a = np.array([0.4, -0.4, 0.2, 0.2, 0.0], np.float32)
    o1, _ = e1.reset(seed=9)
    o2, _ = e2.reset(seed=9)
    o0, _ = e0.reset(seed=9)
    assert np.array_equal(o1, o0)  # the same start: randomisation draws come after
    for _ in range(10):
        o1 = e1.step(a)[0]
        o2 = e2.step(a)[0]
        o0 = e0.step(a)[0]
    assert np.array_equal(o1, o2) and not np.array_equal(o1, o0)
    sim = e1.unwrapped.sim
    m = sum(p.mass for p in sim.ac.masses)
    m0 = sum(p.mass for p in e0.unwrapped.sim.ac.masses)
    assert 0.8 * m0 <= m <= 1.2 * m0 and m != m0
    assert 8.0 <= sim.actuators.omega[0] <= 30.0


def test_turbulence_and_steady_wind_reach_the_aircraft():
    calm = make(task="hold", turbulence="none", perturbation_scale=0.0)
    gust = make(task="hold", turbulence="severe", perturbation_scale=0.0)
    wind = make(task="hold", turbulence="none", perturbation_scale=0.0, wind_e=(5.0, 0.0, 0.0))
    outs = []
    for env in (calm, gust, wind):
        env.reset(seed=0)
        for _ in range(50):
            *_, info = env.step(np.zeros(5, np.float32))
        outs.append(info)
    assert abs(outs[0]["beta"]) < 1e-6 and abs(outs[1]["beta"]) > 1e-4
    # a steady head/tail wind at trim airspeed: still trimmed in the air mass
    assert abs(outs[2]["airspeed_error"]) < 0.5 and np.array_equal(outs[2]["wind_e"], [5, 0, 0])
    # the ground track drifts with the wind
    R = wind.unwrapped._state.R_e - calm.unwrapped._state.R_e
    assert np.linalg.norm(R) == pytest.approx(5.0 * 1.0, rel=0.05)


def test_sensor_noise_is_seeded_and_spares_the_previous_action():
    e1, e2 = make(sensor_noise=0.05), make(sensor_noise=0.05)
    o1, _ = e1.reset(seed=2)
    o2, _ = e2.reset(seed=2)
    assert np.array_equal(o1, o2)
    clean, _ = make().reset(seed=2)
    d = o1 - clean
    assert 0.02 < np.std(d[:24]) < 0.1 and np.all(d[24:] == 0)
    p1 = e1.step(np.full(5, 0.25, np.float32))[0]
    assert np.all(p1[-5:] == 0.25)


def test_human_mode_renders_headless():
    env = make(render_mode="human", episode_s=1.0, max_episode_steps=50, task="hold",
               turbulence="none", success_hold_s=0.5)  # fmt: skip
    env.reset(seed=0)
    env.step(np.zeros(5, np.float32))
    env.close()


def test_default_rk4_step_is_converged_in_closed_loop():
    """The default 20 ms RK4 step against 8 substeps (2.5 ms) over 30 s of PID turns,
    the env's own loop: within 0.05 deg of attitude and 0.005 m/s of airspeed
    (measured 0.005 deg and 1e-4 m/s), far inside the fast path's 1 deg / 1 m/s."""
    import math

    from agents.controllers import make_controller

    runs = []
    for sub in (None, 8):
        env = make(substeps=sub)
        obs, info = env.reset(seed=3)
        pid = make_controller("pid", env)
        pid.reset(obs, info)
        out = []
        for _ in range(1500):
            obs, _, te, tr, info = env.step(pid(obs, info))
            out.append((info["roll"], info["pitch"], info["heading"], info["airspeed"]))
            assert not te
        runs.append(np.array(out))
    A, B = runs
    d = np.abs(A - B)
    d[:, 2] = np.abs((A[:, 2] - B[:, 2] + math.pi) % (2 * math.pi) - math.pi)
    assert abs(info["heading_error_target"]) < math.radians(5)  # the turn is flown
    assert math.degrees(d[:, :3].max()) < 0.05
    assert d[:, 3].max() < 0.005
