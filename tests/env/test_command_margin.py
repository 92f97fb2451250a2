"""``command_margin_deg``: the servos' travel limits inside the hard stops. Every morph
command is clipped to [lower + margin, upper - margin], in both action modes; v1 sets 2
deg, the class (v0) 0. A command held at its limit then leaves the wing off its stop (no
stop contact in the strict criterion's sense); bad values name the kwarg."""

import math

import gymnasium as gym
import numpy as np
import pytest

import morphgym  # noqa: F401
from morphgym.envs.gull_wing import MorphingGullWingEnv
from morphgym.envs.quality import on_stop
from morphgym.registry import ENV_ID_V1, V1_KWARGS

pytestmark = pytest.mark.filterwarnings("ignore:.*out of date.*:DeprecationWarning")

RATE = {"actuation": "antisymmetric", "action_mode": "rate", "control_hz": 10.0}


@pytest.mark.parametrize("v", [-1.0, 10.5, math.nan, "2"])
def test_bad_margin_names_the_kwarg(v):
    with pytest.raises(ValueError, match=r"^command_margin_deg="):
        MorphingGullWingEnv(command_margin_deg=v)


def test_v1_sets_two_degrees_the_class_none():
    assert V1_KWARGS["command_margin_deg"] == 2.0
    assert MorphingGullWingEnv().command_margin_deg == 0.0
    e = gym.make(ENV_ID_V1).unwrapped
    np.testing.assert_allclose(e.cmd_hi, e.q_hi - math.radians(2.0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(e.cmd_lo, e.q_lo + math.radians(2.0), rtol=0, atol=1e-15)


def _push(env, action, steps):
    env.reset(seed=0)
    info = {}
    for _ in range(steps):
        _, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
    return info


@pytest.mark.parametrize("mode", ["rate", "absolute"])
def test_a_command_held_at_its_limit_stays_off_the_stop(mode):
    """Full antisymmetric command for 6 s: gull_left's command sits at its travel limit,
    2 deg short of the stop, and the wing never touches the stop on the way."""
    kw = dict(RATE, action_mode=mode, perturbation_scale=0.0, max_roll_deg=179.0)
    e = gym.make(ENV_ID_V1, **kw).unwrapped
    iL = e.ac.morph_names.index("gull_left")
    info = _push(e, np.array([1.0, 0.0, 0.0, 0.0]), 60)
    assert info["commands"][iL] == pytest.approx(e.q_hi[iL] - math.radians(2.0), abs=1e-12)
    rec = e.episode_record()
    q = rec["y"][:, 13 : 13 + e.n]
    assert not on_stop(q, rec["q_lower"], rec["q_upper"]).any()
    assert q[:, iL].max() > e.q_hi[iL] - math.radians(2.5)  # it did get there


def test_without_a_margin_the_command_reaches_the_stop():
    e = MorphingGullWingEnv(**RATE, perturbation_scale=0.0, max_roll_deg=179.0)
    iL = e.ac.morph_names.index("gull_left")
    info = _push(e, np.array([1.0, 0.0, 0.0, 0.0]), 60)
    assert info["commands"][iL] == pytest.approx(e.q_hi[iL], abs=1e-12)
