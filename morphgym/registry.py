"""The registered versions of the env: what each changes of the class's defaults.

The class's own defaults are v0's, so ``MorphingGullWing-v0`` keeps the behaviour its
published results were taken with. A later version is the same class with the kwargs
below (gymnasium's ``EnvSpec.kwargs``); a user's kwargs still override them. The
env's docstring, "Version History", says why each changed.
"""

from __future__ import annotations

ENV_ID_V0 = "MorphingGullWing-v0"
ENV_ID_V1 = "MorphingGullWing-v1"

V1_KWARGS = {
    # the settled criterion: no roll oscillation, no stop contact, no chatter over the
    # hold window, besides v0's heading and altitude tolerances
    "success_roll_p2p_deg": 5.0,
    # no porpoising: pitch peak to peak over the hold window (lqr, pid <= 0.8 deg)
    "success_pitch_p2p_deg": 2.0,
    "success_cmd_rate_deg_s": 20.0,
    "success_no_stop_contact": True,
    # rate-limited actuators of a servo class that fits the vehicle (docs/actuators.md)
    "actuator_rate_limit_deg_s": (40.0, 70.0),
    # the servos' travel limits 2 deg inside the hard stops (software limits, as on a real
    # airframe): a command held at its limit no longer rests the wing on its stop
    "command_margin_deg": 2.0,
}

VERSIONS = {ENV_ID_V0: {}, ENV_ID_V1: V1_KWARGS}

# gymnasium.register's time limit and reward threshold per version. v0 registered a
# TimeLimit of 1500 steps (30 s at its 50 Hz), which also cut any longer episode
# (``episode_s=35`` at 50 Hz) before the env's own end. From v1 the env's ``episode_s``
# is the only time limit (it truncates by itself, and so does the batched env), and no
# reward threshold is claimed: the success criterion is the measure.
SPEC_LIMITS = {
    ENV_ID_V0: {"max_episode_steps": 1500, "reward_threshold": 1200.0},
    ENV_ID_V1: {"max_episode_steps": None, "reward_threshold": None},
}
