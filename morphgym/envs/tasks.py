"""Tasks of MorphingGullWing-v0: the reference heading and the reward terms.

``turn``: the reference heading psi_ref(t) starts at the initial heading and,
after ``start_s``, turns by the drawn heading change with a trapezoidal rate
profile: the rate ramps at ``accel`` to at most ``rate_max``, cruises and ramps
down, so that psi_ref, its rate and (piecewise) its acceleration are continuous
and bounded (a bank cannot be set instantaneously). ``hold``: psi_ref is the
initial heading throughout.
"""

from __future__ import annotations

import math


class HeadingProfile:
    """Rate-limited reference heading: psi_ref(t) = psi0 + sign * s(t - start_s).

    Args:
        psi0: initial heading, rad. change: signed heading change, rad.
        rate_max: rad/s (> 0). accel: rad/s^2 (> 0). start_s: s.
    """

    def __init__(self, psi0: float, change: float, rate_max: float, accel: float, start_s=0.0):
        self.psi0 = float(psi0)
        self.change = float(change)
        self.sign = 1.0 if change >= 0 else -1.0
        D = abs(self.change)
        self.a = float(accel)
        self.start = float(start_s)
        if D >= rate_max**2 / accel:
            self.r = float(rate_max)
            self.t_ramp = self.r / self.a
            self.t_cruise = (D - self.r**2 / self.a) / self.r
        else:  # triangular profile: the peak rate is never reached
            self.r = math.sqrt(D * self.a)
            self.t_ramp = self.r / self.a
            self.t_cruise = 0.0
        self.D = D
        self.duration = 2.0 * self.t_ramp + self.t_cruise

    @staticmethod
    def duration_of(change: float, rate_max: float, accel: float) -> float:
        """Seconds the profile needs for a heading change (rad)."""
        D = abs(change)
        if D >= rate_max**2 / accel:
            return rate_max / accel + D / rate_max
        return 2.0 * math.sqrt(D / accel)

    @property
    def params(self):
        """(psi0, sign, D, accel, rate, t_ramp, t_cruise, start_s) as a float64 array:
        the profile for the compiled step (:func:`morphgym.envs._kernels.profile_at`,
        the same arithmetic as :meth:`at`)."""
        import numpy as np

        return np.array([self.psi0, self.sign, self.D, self.a, self.r, self.t_ramp,
                         self.t_cruise, self.start])  # fmt: skip

    @property
    def target(self) -> float:
        return self.psi0 + self.change

    def at(self, t: float) -> tuple[float, float]:
        """(psi_ref, its rate) at time t (rad, rad/s)."""
        tau = t - self.start
        if tau <= 0.0 or self.D == 0.0:
            return self.psi0, 0.0
        a, r, tr, tc = self.a, self.r, self.t_ramp, self.t_cruise
        if tau < tr:
            s, v = 0.5 * a * tau * tau, a * tau
        elif tau < tr + tc:
            s, v = 0.5 * r * tr + r * (tau - tr), r
        elif tau < 2 * tr + tc:
            u = 2 * tr + tc - tau
            s, v = self.D - 0.5 * a * u * u, a * u
        else:
            s, v = self.D, 0.0
        return self.psi0 + self.sign * s, self.sign * v


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# reward: r = sum of these terms (in this order); weights are the env's reward_weights
REWARD_TERMS = (
    "alive",
    "heading",
    "altitude",
    "airspeed",
    "sideslip",
    "control_rate",
    "morph_energy",
    "termination",
    "roll_rate",
    "pitch_rate",
)
DEFAULT_WEIGHTS = {
    "alive": 1.0,
    "heading": 0.4,
    "altitude": 0.2,
    "airspeed": 0.1,
    "sideslip": 0.1,
    "control_rate": 0.1,
    "morph_energy": 0.0,
    "termination": 0.0,
    "roll_rate": 0.0,
    "pitch_rate": 0.0,
}
# error scales of the saturating quadratic penalties min((e / scale)^2, 1)
HEADING_SCALE = math.radians(30.0)
ALTITUDE_SCALE = 30.0  # m
AIRSPEED_SCALE = 10.0  # m/s
SIDESLIP_SCALE = math.radians(5.0)
MORPH_RATE_SCALE = 2.0  # rad/s
ROLL_RATE_SCALE = math.radians(10.0)  # rad/s, the body roll rate p
PITCH_RATE_SCALE = math.radians(10.0)  # rad/s, the body pitch rate q
# the penalties' shape of the error-scaled x = e / scale (reward_shape): "quadratic"
# min(x^2, 1), flat near zero; "asymptotic" |x| / (1 + |x|), a slope of 1 at zero, so that
# an error of a few percent of its scale still costs a few percent of the term's weight
REWARD_SHAPES = ("quadratic", "asymptotic")


def check_weights(weights) -> dict:
    """Defaults updated by ``weights`` (a dict of finite numbers >= 0); ValueError naming it."""
    w = dict(DEFAULT_WEIGHTS)
    if weights is None:
        return w
    if not isinstance(weights, dict):
        raise ValueError(f"reward_weights={weights!r}: expected a dict {{term: weight}}")
    for k, v in weights.items():
        if k not in DEFAULT_WEIGHTS:
            raise ValueError(
                f"reward_weights[{k!r}]: unknown term; allowed: {', '.join(REWARD_TERMS)}"
            )
        if (
            not isinstance(v, int | float)
            or isinstance(v, bool)
            or not math.isfinite(v)
            or v < 0.0
        ):
            raise ValueError(f"reward_weights[{k!r}]={v!r}: must be a finite number >= 0")
        w[k] = float(v)
    return w


def penalty(e: float, scale: float, shape: str = "quadratic") -> float:
    """The error penalty in [0, 1] of error ``e`` at ``scale`` (REWARD_SHAPES)."""
    x = e / scale
    if shape == "asymptotic":
        return abs(x) / (1.0 + abs(x))
    return min(x * x, 1.0)


def reward_terms(w, e_psi, e_h, e_V, beta, da_sq_mean, p_sq_mean, terminated,
                 roll_rate=0.0, pitch_rate=0.0, shape="quadratic") -> dict:  # fmt: skip
    """The named reward terms (see the env docstring); their sum is the reward.

    ``roll_rate``, ``pitch_rate``: the body rates p and q (rad/s); their terms damp a
    rocking bank and porpoising, which the tracking terms do not see (weights of 0 leave
    the reward's bits as they were). ``shape``: the env's ``reward_shape``, the form of
    the six error penalties (:func:`penalty`)."""

    def _sat(e, scale):
        return penalty(e, scale, shape)

    return {
        "alive": w["alive"],
        "heading": -w["heading"] * _sat(e_psi, HEADING_SCALE),
        "altitude": -w["altitude"] * _sat(e_h, ALTITUDE_SCALE),
        "airspeed": -w["airspeed"] * _sat(e_V, AIRSPEED_SCALE),
        "sideslip": -w["sideslip"] * _sat(beta, SIDESLIP_SCALE),
        "control_rate": -w["control_rate"] * min(da_sq_mean / 4.0, 1.0),
        "morph_energy": -w["morph_energy"] * min(p_sq_mean / MORPH_RATE_SCALE**2, 1.0),
        "termination": -w["termination"] if terminated else 0.0,
        "roll_rate": -w["roll_rate"] * _sat(roll_rate, ROLL_RATE_SCALE) if w["roll_rate"] else 0.0,
        "pitch_rate": -w["pitch_rate"] * _sat(pitch_rate, PITCH_RATE_SCALE)
        if w["pitch_rate"]
        else 0.0,
    }


def total(terms: dict) -> float:
    """The reward: the terms summed in REWARD_TERMS order (the same float every time)."""
    r = 0.0
    for k in REWARD_TERMS:
        r += terms[k]
    return r


__all__ = [
    "DEFAULT_WEIGHTS",
    "REWARD_SHAPES",
    "REWARD_TERMS",
    "HeadingProfile",
    "penalty",
    "reward_terms",
    "total",
    "wrap",
]
