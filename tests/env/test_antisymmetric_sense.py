"""The antisymmetric layout in the paper's sense, on the vehicle as it is.

A positive antisymmetric action (right wing toward the inverted gull, left toward
the seagull) must give the paper's right turn (Figs. 18-20): the body first rolls
*left* while the wings fold (the adverse M4 roll, from the folding wings' angular
momentum), then the aerodynamics bank it right and the heading increases. The
negative action is the mirror image. This is a check of physics and trim choice
together: about the seagull trim the same command would roll the aircraft left.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

import morphgym  # noqa: F401


def _fly(sign, seconds=6.0):
    env = gym.make(
        "MorphingGullWing-v0",
        actuation="antisymmetric",
        task="hold",
        turbulence=None,
        perturbation_scale=0.0,
    )
    obs, info = env.reset(seed=3)
    assert env.unwrapped.trim_gull_deg == 0.0
    a = np.zeros(env.action_space.shape, dtype=np.float32)
    a[0] = sign * 0.3
    roll, heading = [], []
    for _ in range(int(seconds * 50)):
        obs, r, term, trunc, info = env.step(a)
        roll.append(info["roll"])
        heading.append(info["heading"])
        assert not term, info.get("termination_detail")
    env.close()
    roll = np.degrees(roll)
    dpsi = np.degrees(np.unwrap(heading))
    return roll, dpsi - dpsi[0]


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_positive_antisymmetric_action_is_a_right_turn(sign):
    roll, dpsi = _fly(sign)
    first = roll[:25]  # the first 0.5 s, while the wings fold
    adverse = float(np.max(-sign * first))  # roll opposite to the turn
    print(f"sign {sign:+}: adverse {adverse:.2f} deg, roll {roll[-1]:.1f}, dpsi {dpsi[-1]:.1f}")
    assert adverse > 0.5, f"no adverse first roll: {first.min():.2f}..{first.max():.2f} deg"
    assert sign * roll[-1] > 20.0, f"final roll {roll[-1]:.1f} deg"
    assert sign * dpsi[-1] > 5.0, f"heading change {dpsi[-1]:.1f} deg"
    assert math.isfinite(roll[-1])
