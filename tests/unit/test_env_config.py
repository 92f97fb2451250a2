"""EnvConfig (morphgym/envs/config.py): every env keyword checked where the config is
made, with the error naming the keyword, the value and what is allowed; the derived
quantities; and the env built from it with the same messages."""

import math

import numpy as np
import pytest

from morphgym.envs.config import ENV_ATTRIBUTES, EnvConfig


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"control_hz": 0}, "control_hz=0.0: must be a finite number in [1.0, 1000.0] Hz"),
        ({"rtol": 0.0}, "rtol=0.0: must be a finite number in (0.0, 0.01] "),
        ({"episode_s": -1}, "episode_s=-1.0: must be a finite number in (0.0, 3600.0] s"),
        ({"max_roll_deg": 200}, "max_roll_deg=200.0: must be a finite number in (0.0, 180.0] deg"),
        ({"model": "stiff"}, "model='stiff'; allowed: 'full', 'inertia_only', 'rigid'"),
        ({"task": "loop"}, "task='loop'; allowed: 'turn', 'hold'"),
        ({"substeps": 2.5}, "substeps=2.5: must be an integer in [1, 100] or None"),
        ({"airspeed_range": (90, 20)}, "airspeed_range[1]=20.0: must be a finite number in"),
        ({"airspeed_range": (95, 90)}, "airspeed_range=(95, 90): low > high"),
        ({"airspeed_range": "fast"}, "airspeed_range='fast': expected (low, high) in [30.0"),
        ({"step_diagnostics": 1}, "step_diagnostics=1: expected True or False"),
        ({"observe_heading_to_go": "on"}, "observe_heading_to_go='on': expected True or False"),
        ({"success_no_stop_contact": "yes"}, "success_no_stop_contact='yes': expected True"),
        ({"wind_e": (0, 0, 60)}, "wind_e=(0, 0, 60): expected 3 finite numbers (NED, m/s)"),
        ({"reward_weights": {"speed": 1.0}}, "reward_weights['speed']: unknown term"),
        ({"reward_shape": "cubic"}, "reward_shape='cubic'; allowed: 'quadratic', 'asymptotic'"),
        ({"turbulence": "storm"}, "turbulence='storm'; allowed:"),
        ({"trim_gull_deg": 50}, "trim_gull_deg=50.0: must be a finite number in [-35.0, 45.0]"),
        ({"actuator_rate_limit_deg_s": (40, 0)}, "actuator_rate_limit_deg_s[1]=0.0"),
        ({"action_rate": 0.5}, "action_rate=0.5: only with action_mode='rate'; allowed: None"),
        ({"action_mode": "rate", "action_rate": (1, 2)}, "action_rate=(1, 2): expected None"),
        ({"action_mode": "delta"}, "action_mode='delta'; allowed: 'absolute', 'rate'"),
        ({"render_mode": "tv"}, "render_mode='tv'; allowed: None, 'human', 'rgb_array'"),
        (
            {"episode_s": 20, "heading_change_deg": [30, 120]},
            "heading_change_deg=[30, 120]: the largest turn ends at 23.00 s (turn_start_s + "
            "profile at turn_rate_deg_s=6.0, turn_accel_deg_s2=3.0), leaving less than "
            "success_hold_s=5.0 s of the episode_s=20 s",
        ),
    ],
)  # fmt: skip
def test_a_bad_value_names_the_field_value_and_range(kw, message):
    with pytest.raises(ValueError) as e:
        EnvConfig(**kw)
    assert message in str(e.value)


def test_the_env_raises_the_config_error():
    from morphgym.envs.gull_wing import MorphingGullWingEnv

    with pytest.raises(ValueError) as e1:
        MorphingGullWingEnv(max_pitch_deg=95.0)
    with pytest.raises(ValueError) as e2:
        EnvConfig(max_pitch_deg=95.0)
    assert str(e1.value) == str(e2.value)
    assert "max_pitch_deg=95.0" in str(e1.value) and "(0.0, 90.0] deg" in str(e1.value)


def test_defaults_and_derived_quantities():
    c = EnvConfig()
    assert c.dt == 1.0 / 50.0 and c.substeps == 1 and c.max_steps == 1500
    assert c.heading_change == c.heading_change_deg == (30.0, 120.0)
    assert c.turn_rate == math.radians(6.0) and c.turn_accel == math.radians(3.0)
    assert c.max_roll == math.radians(85.0) and c.max_pitch == math.radians(60.0)
    assert c.success_heading_tol == math.radians(5.0) and c.success_altitude_tol == 30.0
    assert c.turbulence == "none" and c.w20 == 0.0
    assert c.trim_gull_deg is None and c.action_rate is None
    assert not c.criterion.strict
    assert isinstance(c.wind_e, np.ndarray) and c.wind_e.shape == (3,)
    assert c.action_names[-1] == "throttle" and len(c.action_names) == 5


def test_normalised_values():
    c = EnvConfig(actuation="antisymmetric", task="hold", control_hz=10, airspeed_range=80,
                  action_mode="rate", success_roll_p2p_deg=5.0)  # fmt: skip
    assert c.trim_gull_deg == 0.0  # "auto" about the flat wing
    assert c.turbulence == "moderate" and c.w20 > 0
    assert c.substeps == 5 and c.dt == 0.1  # RK4 steps of at most 20 ms
    assert c.airspeed_range == (80.0, 80.0)
    np.testing.assert_array_equal(c.action_rate, [0.5, 0.5, 0.5, 0.5])
    assert c.criterion.strict and c.criterion.roll_p2p == math.radians(5.0)


def test_every_env_attribute_is_a_config_field():
    c = EnvConfig()
    for name in ENV_ATTRIBUTES:
        assert hasattr(c, name), name


def test_the_reward_shapes_closed_forms():
    """tasks.penalty: min(x^2, 1) and |x| / (1 + |x|) of x = e / scale, at hand-worked
    points; the asymptotic form's slope at zero is 1 / scale and it never saturates."""
    from morphgym.envs.tasks import penalty

    assert penalty(0.5, 2.0) == 0.0625 and penalty(-3.0, 2.0) == 1.0
    assert penalty(0.5, 2.0, "asymptotic") == 0.2  # x = 0.25: 0.25 / 1.25
    assert penalty(-6.0, 2.0, "asymptotic") == 0.75  # x = -3: 3 / 4
    assert penalty(1e-6, 1.0, "asymptotic") == pytest.approx(1e-6, rel=1e-5)
    assert penalty(1e6, 1.0, "asymptotic") < 1.0
