"""The classical controllers on the env: measured channel signs, a 30 s hold in the
envelope for each, and the pid's adverse roll on a 90 deg turn (measured, printed)."""

import math

import gymnasium as gym
import numpy as np
import pytest

import morphgym  # noqa: F401
from agents.controllers import CONTROLLERS, make_controller
from agents.metrics import EpisodeTracker


def _env(**kw):
    kw.setdefault("actuation", "antisymmetric")
    return gym.make("MorphingGullWing-v0", **kw)


def _hold(env, a, steps):
    for _ in range(steps):
        _, _, term, _, info = env.step(a)
        assert not term, info["termination"]
    return info


def test_channel_signs_as_the_controllers_assume():
    """The senses agents/controllers.py is written with, on the current model."""
    from agents.controllers import probe_roll

    # flat-wing trim (antisymmetric default): positive turns right after an adverse roll
    env = _env(perturbation_scale=0.0, step_diagnostics=True, task="hold", turbulence=None)
    obs, _ = env.reset(seed=0)
    roll0 = math.atan2(obs[6], obs[7])
    rolls = []
    for _ in range(200):
        obs, _, term, _, info = env.step(np.array([0.3, 0, 0, 0], np.float32))
        assert not term
        rolls.append(info["roll"] - roll0)
    assert min(rolls[:50]) < math.radians(-1.0)  # first the wrong way (left)
    assert rolls[-1] > math.radians(10.0)  # then a right bank
    assert probe_roll(env)[0] == 1.0
    # about the seagull trim the same command rolls left throughout
    env = _env(perturbation_scale=0.0, trim_gull_deg=None)
    assert probe_roll(env)[0] == -1.0
    obs, _ = env.reset(seed=0)
    alpha0 = float(obs[1]) * 0.35  # the observation's alpha / 0.35
    info = _hold(env, np.array([0, 0, 0.05, 0], np.float32), 10)
    assert info["alpha"] < alpha0 - math.radians(0.5)  # positive ruddervon: nose down
    env.reset(seed=0)
    info = _hold(env, np.array([0, 0, 0, 0.1], np.float32), 50)
    assert info["airspeed_error"] > 0.2
    # independent layout: flattening the left gull from the seagull trim rolls right
    env = _env(actuation="independent", perturbation_scale=0.0)
    _, i0 = env.reset(seed=0)
    a = np.zeros(5, np.float32)
    a[0] = -i0["trim"]["gull_left"]
    info = _hold(env, a, 50)
    assert info["roll"] > math.radians(5)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_controller_holds_30_s_in_the_envelope(name):
    env = _env(task="hold", step_diagnostics=False)  # moderate Dryden turbulence by default
    ctrl = make_controller(name, env)
    obs, info = env.reset(seed=3)
    ctrl.reset(obs, info)
    done = False
    k = 0
    while not done:
        a = ctrl(obs, info)
        assert a.shape == env.action_space.shape and np.all(np.abs(a) <= 1)
        obs, _, term, trunc, info = env.step(a)
        assert not term, f"{name}: terminated at {info['t']:.2f} s: {info['termination']}"
        done = trunc
        k += 1
    assert k == 1500 and info["t"] == pytest.approx(30.0)


def test_pid_turns_and_its_adverse_roll_is_reported(capsys):
    env = _env(step_diagnostics=True)
    ctrl = make_controller("pid", env)
    obs, info = env.reset(seed=1, options={"heading_change_deg": 90.0})
    ctrl.reset(obs, info)
    tr = EpisodeTracker()
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(ctrl(obs, info))
        tr.add(info, r)
        done = term or trunc
    s = tr.summary()
    with capsys.disabled():
        print(
            f"\npid, 90 deg antisymmetric turn (seed 1): adverse roll {s['adverse_roll_deg']:.3f}"
            f" deg, peak |M4x| {s['peak_M4_roll_Nm']:.1f} N m vs peak |Lx| "
            f"{s['peak_aero_roll_Nm']:.1f} N m, heading RMSE {s['heading_rmse_deg']:.2f} deg"
        )
    assert s["termination"] is None
    assert math.isfinite(s["time_to_5deg_s"])  # it really turns through 90 deg
    assert s["adverse_roll_deg"] >= 0.0 and math.isfinite(s["adverse_roll_deg"])
    assert s["peak_M4_roll_Nm"] > 0.0
