"""SAC's smoothness terms (agents/sac.py, the CAPS form), on Pendulum-v1 so that no
morphgym kernel compiles: the terms equal their formula, they do what they are for (a
smoother actor than plain SAC's from the same start), they are off by default, and the
saved model is a plain SAC zip that acts the same."""

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

from agents.sac import check_smoothness, regularized_sac  # noqa: E402


def _model(seed=0, **kw):
    cls = regularized_sac()
    env = gym.make("Pendulum-v1")
    m = cls("MlpPolicy", env, seed=seed, learning_starts=0, batch_size=64, buffer_size=5000,
            policy_kwargs=dict(net_arch=[32, 32]), device="cpu", **kw)  # fmt: skip
    # a replay buffer of random transitions, the same for every model of this seed
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    for _ in range(600):
        a = rng.uniform(-1, 1, size=1).astype(np.float32)
        nxt, r, te, tr, _ = env.step(2.0 * a)
        m.replay_buffer.add(obs[None], nxt[None], a[None], np.array([r]), np.array([te]),
                            [{}])  # fmt: skip
        obs = nxt if not (te or tr) else env.reset()[0]
    from stable_baselines3.common.logger import configure

    m.set_logger(configure(None, []))
    return m


def _consecutive_change(m) -> float:
    """Mean |m(s) - m(s')| of the actor's deterministic action over the whole buffer."""
    n = m.replay_buffer.size()
    o = torch.as_tensor(m.replay_buffer.observations[:n, 0])
    o2 = torch.as_tensor(m.replay_buffer.next_observations[:n, 0])
    with torch.no_grad():
        a = torch.tanh(m.actor.get_action_dist_params(o)[0])
        a2 = torch.tanh(m.actor.get_action_dist_params(o2)[0])
    return float((a - a2).norm(dim=1).mean())


@pytest.mark.parametrize(
    "value, msg",
    [
        ([0.1], "expected a dict"),
        ({"temporl": 0.1}, "smoothness['temporl']: unknown key"),
        ({"temporal": -1.0}, "smoothness['temporal']=-1.0: must be a finite number >= 0"),
        ({"spatial": float("nan")}, "smoothness['spatial']=nan"),
        ({"spatial": 0.1, "sigma": 0.0}, "smoothness['sigma']=0.0: must be > 0"),
    ],
)
def test_bad_smoothness_names_the_key(value, msg):
    with pytest.raises(ValueError) as e:
        check_smoothness(value)
    assert msg in str(e.value)


def test_defaults_are_off():
    assert check_smoothness(None) == {"temporal": 0.0, "spatial": 0.0, "sigma": 0.05}
    m = _model()
    m.set_smoothness({"temporal": 0.0})
    assert m.smoothness is None  # zero weights: SB3's own train()


def test_terms_equal_their_formula():
    m = _model()
    m.set_smoothness({"temporal": 0.3, "spatial": 0.7, "sigma": 0.1})
    d = m.replay_buffer.sample(64)
    torch.manual_seed(5)
    terms = m._smoothness_terms(d, m._mean_action(d.observations))
    with torch.no_grad():
        mu = lambda x: np.tanh(m.actor.get_action_dist_params(x)[0].numpy())  # noqa: E731
        a, a2 = mu(d.observations), mu(d.next_observations)
        torch.manual_seed(5)
        noisy = d.observations + 0.1 * torch.randn_like(d.observations)
        a3 = mu(noisy)
    temporal = 0.3 * np.mean(np.sqrt(((a - a2) ** 2).sum(axis=1)))
    spatial = 0.7 * np.mean(np.sqrt(((a - a3) ** 2).sum(axis=1)))
    assert float(terms["smooth_temporal"].detach()) == pytest.approx(temporal, rel=1e-5)
    assert float(terms["smooth_spatial"].detach()) == pytest.approx(spatial, rel=1e-5)


def test_temporal_term_smooths_the_actor():
    """From the same initial networks and buffer, 300 gradient steps with a large
    temporal weight leave the actor's step-to-step action change well below plain
    SAC's, which the same steps leave where its critic takes it."""
    plain, smooth = _model(), _model()
    smooth.set_smoothness({"temporal": 1.0})
    for m in (plain, smooth):
        m.train(gradient_steps=300, batch_size=64)
    c_plain, c_smooth = _consecutive_change(plain), _consecutive_change(smooth)
    assert c_smooth < 0.5 * c_plain, (c_smooth, c_plain)


def test_plain_when_off_and_the_zip_is_plain_sac(tmp_path):
    """Without smoothness (or anchor) train() is SB3's: the same networks bit for bit
    as stable_baselines3.SAC's after the same updates. A smoothed model saves as a SAC
    zip that SB3's SAC loads and that acts the same."""
    from stable_baselines3 import SAC

    ours = _model(seed=3)
    ref = SAC("MlpPolicy", gym.make("Pendulum-v1"), seed=3, learning_starts=0, batch_size=64,
              buffer_size=5000, policy_kwargs=dict(net_arch=[32, 32]), device="cpu")  # fmt: skip
    ref.replay_buffer = ours.replay_buffer
    ref.set_logger(ours.logger)
    for a, b in zip(ours.policy.parameters(), ref.policy.parameters(), strict=True):
        assert torch.equal(a, b)  # the same seed: the same initial networks
    for m in (ours, ref):
        np.random.seed(11)  # the replay buffer samples from numpy's global generator
        torch.manual_seed(11)
        m.train(gradient_steps=20, batch_size=64)
    for a, b in zip(ours.policy.parameters(), ref.policy.parameters(), strict=True):
        assert torch.equal(a, b)

    sm = _model(seed=4)
    sm.set_smoothness({"temporal": 0.5, "spatial": 0.5})
    sm.train(gradient_steps=5, batch_size=64)
    path = tmp_path / "smooth.zip"
    sm.save(path)
    back = SAC.load(path, device="cpu")
    obs = np.random.default_rng(0).normal(size=(16, 3)).astype(np.float32)
    np.testing.assert_array_equal(
        back.predict(obs, deterministic=True)[0], sm.predict(obs, deterministic=True)[0]
    )


def test_gradient_probe_names_a_bad_model():
    """scripts/critic_action_gradient.py: a missing file or a PPO model is one line."""
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).parents[2] / "scripts" / "critic_action_gradient.py"
    spec = importlib.util.spec_from_file_location("critic_action_gradient", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with pytest.raises(SystemExit) as e:
        mod.main(["/nonexistent/model.zip"])
    assert "/nonexistent/model.zip" in str(e.value) and "no such file" in str(e.value)
    ppo = path.parents[1] / "agents" / "pretrained" / "ppo_antisymmetric_v1.zip"
    with pytest.raises(SystemExit) as e:
        mod.main([str(ppo)])
    assert "a PPO model; needs SAC" in str(e.value)


@pytest.mark.parametrize("tau", [0.0, 1.5, -0.1, True, "0.01", float("nan")])
def test_bad_actor_ema_names_itself(tau):
    from agents.sac import check_actor_ema

    with pytest.raises(ValueError, match=r"actor_ema=.*: must be a number in \(0, 1\]"):
        check_actor_ema(tau)


def test_actor_ema_is_the_average_that_acts_and_saves(tmp_path):
    """actor_ema: after a train() call of g gradient steps the averaged weights are
    (1 - tau)^g of the old average plus the rest of the live weights; the averaged
    actor gives the deterministic actions and is the actor of the saved zip, which
    SB3's SAC loads; the live actor, which trains and explores, is left as it was."""
    from stable_baselines3 import SAC

    m = _model(seed=5)
    tau, g = 0.2, 4
    m.set_actor_ema(tau)
    m.train(gradient_steps=20, batch_size=64)  # average and live actor now differ
    old = [p.detach().clone() for p in m.actor_avg.parameters()]
    m.train(gradient_steps=g, batch_size=64)
    k = (1.0 - tau) ** g
    for p_avg, p_old, w in zip(m.actor_avg.parameters(), old, m.actor.parameters(), strict=True):
        torch.testing.assert_close(p_avg, k * p_old + (1.0 - k) * w, rtol=1e-6, atol=1e-7)
    obs = np.random.default_rng(1).normal(size=(16, 3)).astype(np.float32)
    with torch.no_grad():
        t = torch.as_tensor(obs)
        avg = np.tanh(m.actor_avg.get_action_dist_params(t)[0].numpy())
        live = np.tanh(m.actor.get_action_dist_params(t)[0].numpy())
    assert np.abs(avg - live).max() > 1e-4
    act = m.predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(act, 2.0 * avg, rtol=1e-5, atol=1e-6)  # Pendulum's +-2
    assert m.policy.actor is m.actor  # the swap undone
    live_before = [p.detach().clone() for p in m.actor.parameters()]
    path = tmp_path / "ema.zip"
    m.save(path)
    assert m.policy.actor is m.actor
    for a, b in zip(m.actor.parameters(), live_before, strict=True):
        assert torch.equal(a, b)
    back = SAC.load(path, device="cpu")
    np.testing.assert_array_equal(back.predict(obs, deterministic=True)[0], act)
